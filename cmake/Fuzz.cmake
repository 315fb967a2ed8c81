# IBRSIM_FUZZ=ON: the libFuzzer build (tests/fuzz, `make fuzz` / `make fuzz-ci`), in a build
# directory of its own with clang (CC=clang CXX=clang++; Debian's clang and libclang-rt-14-dev).
# Every target is compiled with coverage instrumentation and AddressSanitizer + UBSan
# (-fsanitize=fuzzer-no-link,address,undefined); only the fuzz programs link libFuzzer's main.
# The Python extension, the benchmarks and the other test suites are not part of this build.
option(IBRSIM_FUZZ "Build the libFuzzer targets (tests/fuzz; clang only)" OFF)
# toml++ 3.3.0 (Debian 12) is compiled into this build header-only, instrumented. Its asserts are
# compiled as in Debian's release library (none: NDEBUG, and gcc's TOML_ASSUME is empty), via
# tests/fuzz/toml_release_asserts.h, so the fuzzer checks what a user's binary does past them;
# its `unreachable` points stay checked (undefined behaviour in the release library as well; the
# reader refuses those inputs first, src/io/toml_guard.h). IBRSIM_FUZZ_STRICT_TOML=ON turns the
# asserts on, to study toml++ itself (it stops at findings the release build does not have).
option(IBRSIM_FUZZ_STRICT_TOML "Fuzz build: toml++'s asserts on (not as in the release library)"
       OFF)
if(IBRSIM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "IBRSIM_FUZZ needs clang (configure with CXX=clang++ in a build directory "
                        "of its own; `make fuzz` does this), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # Shadow the cache options for this build: an uninstrumented interpreter cannot load an
  # instrumented extension, and neither the benchmarks nor the gcc test suites belong here.
  set(IBRSIM_BUILD_PYTHON OFF)
  set(IBRSIM_BUILD_BENCH OFF)
  set(IBRSIM_BUILD_TESTS OFF)
  # -O1 also in Debug (the Makefile's choice: Eigen's and the library's asserts stay on); line
  # tables are enough for symbolised stacks and build much faster than full debug info.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -O1 -gline-tables-only)
  add_link_options(-fsanitize=address,undefined)
  # Debian's toml++ is a shared library built without instrumentation: use it header-only here,
  # so that the TOML parser itself is instrumented (coverage and sanitizers). Defining the
  # imported target first makes tomlplusplusConfig.cmake keep it (it checks `if(NOT TARGET)`).
  set(_toml_options "")
  if(NOT IBRSIM_FUZZ_STRICT_TOML)
    set(_toml_options -include ${CMAKE_SOURCE_DIR}/tests/fuzz/toml_release_asserts.h)
  endif()
  find_path(IBRSIM_TOMLPP_INCLUDE_DIR toml++/toml.h REQUIRED)
  add_library(tomlplusplus::tomlplusplus INTERFACE IMPORTED)
  set_target_properties(tomlplusplus::tomlplusplus PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${IBRSIM_TOMLPP_INCLUDE_DIR}"
    INTERFACE_COMPILE_DEFINITIONS "TOML_HEADER_ONLY=1"
    INTERFACE_COMPILE_OPTIONS "${_toml_options}")
endif()

// Force-included into toml++ by the fuzz build (cmake/Fuzz.cmake) unless
// IBRSIM_FUZZ_STRICT_TOML is on: toml++'s internal asserts compiled as they are in the library
// the release build links, Debian 12's libtomlplusplus.so.3 (built with NDEBUG by gcc, whose
// TOML_ASSUME is empty): as nothing. The fuzzer then checks what a user's binary does after
// such an assert (it must end in a parse error or a table, memory-safe), instead of stopping at
// asserts the release library does not have. TOML_UNREACHABLE stays checked by UBSan: it is
// __builtin_unreachable in the release library too (src/io/toml_guard.h keeps those inputs out).
#pragma once
#define TOML_ASSERT(...) ((void)0)

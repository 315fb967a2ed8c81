# The Python package: the _ibrsim extension (pybind11) and the pure-Python modules, laid out in
# ${CMAKE_BINARY_DIR}/python/ibrsim so that PYTHONPATH=build/python imports it without installing.
# Always for Debian's /usr/bin/python3 (the one with numpy, matplotlib and pytest).
set(PYBIND11_FINDPYTHON ON)
find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_ibrsim NO_EXTRAS bindings.cc)
target_link_libraries(_ibrsim PRIVATE ibrsim_lib)
# The library's warnings (and -Werror with IBRSIM_WERROR) for the bindings too. pybind11's and
# Python's headers come from imported targets, whose include directories CMake passes as -isystem:
# their own warnings stay out of the build.
ibrsim_set_warnings(_ibrsim)
set_target_properties(_ibrsim PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/ibrsim)

set(IBRSIM_PY_SOURCES __init__.py figures.py __main__.py)
foreach(f ${IBRSIM_PY_SOURCES})
  configure_file(${CMAKE_CURRENT_SOURCE_DIR}/ibrsim/${f} ${CMAKE_BINARY_DIR}/python/ibrsim/${f} COPYONLY)
endforeach()

# `cmake --install build` puts the package into the interpreter's site-packages (or
# -DIBRSIM_PYTHON_INSTALL_DIR=...).
set(IBRSIM_PYTHON_INSTALL_DIR "${Python_SITEARCH}" CACHE PATH "Where to install the ibrsim Python package")
install(TARGETS _ibrsim LIBRARY DESTINATION ${IBRSIM_PYTHON_INSTALL_DIR}/ibrsim)
# The HDF5 writer, opened beside the extension (io/hdf5_table.h).
if(TARGET ibrsim_hdf5)
  add_dependencies(_ibrsim ibrsim_hdf5)
  install(TARGETS ibrsim_hdf5 LIBRARY DESTINATION ${IBRSIM_PYTHON_INSTALL_DIR}/ibrsim)
endif()
foreach(f ${IBRSIM_PY_SOURCES})
  install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/ibrsim/${f} DESTINATION ${IBRSIM_PYTHON_INSTALL_DIR}/ibrsim)
endforeach()

# tests/common.h: helpers every suite shares.
include_directories(${CMAKE_CURRENT_SOURCE_DIR})

include(GoogleTest)

add_executable(ibrsim_unit_tests
  unit/test_core.cc
  unit/test_network.cc
  unit/test_control.cc
  unit/test_negative_sequence.cc
  unit/test_scenario.cc
  unit/test_analysis.cc
  unit/test_devices.cc
  unit/test_rms.cc
  unit/test_sparse_rms.cc
  unit/test_sweep.cc
  unit/test_hdf5_table.cc
  unit/test_powerflow.cc
  unit/test_sync_machine.cc
  unit/test_compliance.cc
  unit/test_comply_unbalanced.cc
  unit/test_comply_swell.cc
  unit/test_emt_unbalanced.cc
  unit/test_sequence_meter.cc
  unit/test_emt_converter_unbalance.cc
  unit/test_sequence_network.cc
  unit/test_open_conductor.cc
  unit/test_smallsignal.cc
  unit/test_smallsignal_sparse.cc
  unit/test_sweep_smallsignal.cc
)
target_link_libraries(ibrsim_unit_tests PRIVATE ibrsim_lib GTest::gtest_main)
target_compile_definitions(ibrsim_unit_tests PRIVATE
  IBRSIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
ibrsim_set_warnings(ibrsim_unit_tests)
if(HDF5_FOUND)
  target_link_libraries(ibrsim_unit_tests PRIVATE HDF5::HDF5)
  add_dependencies(ibrsim_unit_tests ibrsim_hdf5)
  set_source_files_properties(unit/test_hdf5_table.cc PROPERTIES COMPILE_DEFINITIONS
                                                                 IBRSIM_HAVE_HDF5=1)
endif()
gtest_discover_tests(ibrsim_unit_tests NO_PRETTY_VALUES TEST_PREFIX "unit." PROPERTIES LABELS "unit;quick")

# Analytic reference problems and the paper's cases (RMS engine).
add_executable(ibrsim_reference_tests reference/test_rms_reference.cc reference/test_domain_cct.cc
                                      reference/test_emt_reference.cc reference/test_line_trip.cc
                                      reference/test_taps.cc
                                      reference/test_smallsignal_reference.cc
                                      reference/test_unbalanced_rms.cc
                                      reference/test_negative_sequence_rms.cc
                                      reference/test_windings.cc
                                      reference/test_open_conductor.cc
                                      reference/test_open_conductor_sources_rms.cc
                                      reference/test_smallsignal_large.cc
                                      reference/test_smallsignal_boundary.cc)
target_link_libraries(ibrsim_reference_tests PRIVATE ibrsim_lib GTest::gtest_main)
target_compile_definitions(ibrsim_reference_tests PRIVATE IBRSIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
ibrsim_set_warnings(ibrsim_reference_tests)
gtest_discover_tests(ibrsim_reference_tests NO_PRETTY_VALUES TEST_PREFIX "reference." PROPERTIES LABELS "reference;quick")

add_executable(ibrsim_regression_tests regression/test_paper_cases.cc regression/test_cross_engine.cc
                                       regression/test_multi_device.cc regression/test_multimachine.cc
                                       regression/test_unbalanced_cross_engine.cc)
target_link_libraries(ibrsim_regression_tests PRIVATE ibrsim_lib GTest::gtest_main)
target_compile_definitions(ibrsim_regression_tests PRIVATE IBRSIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
ibrsim_set_warnings(ibrsim_regression_tests)
gtest_discover_tests(ibrsim_regression_tests NO_PRETTY_VALUES TEST_PREFIX "regression." PROPERTIES LABELS "regression;quick")

# The command-line program as a user runs it: exit codes and messages.
add_executable(ibrsim_cli_tests cli/test_cli.cc cli/test_hostile_input.cc cli/test_sweep_cli.cc
                               cli/test_issue24_memory.cc cli/test_channels_cli.cc
                               cli/test_powerflow_cli.cc cli/test_taps_cli.cc
                               cli/test_issue24_export_matpower.cc
                               cli/test_issue24_sweep.cc
                               cli/test_issue24_engines.cc
                               cli/test_comply_cli.cc
                               cli/test_unbalanced_faults_cli.cc
                               cli/test_unbalanced_rms_cli.cc
                               cli/test_windings_cli.cc
                               cli/test_smallsignal_cli.cc)
target_link_libraries(ibrsim_cli_tests PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(ibrsim_cli_tests PRIVATE
  IBRSIM_BINARY="$<TARGET_FILE:ibrsim>"
  IBRSIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(ibrsim_cli_tests ibrsim)
ibrsim_set_warnings(ibrsim_cli_tests)
gtest_discover_tests(ibrsim_cli_tests NO_PRETTY_VALUES TEST_PREFIX "cli." PROPERTIES LABELS "cli;quick")

# The Python package (pytest from Debian's python3-pytest, for /usr/bin/python3).
if(TARGET _ibrsim)
  add_test(NAME python.pytest
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python)
  set_tests_properties(python.pytest PROPERTIES
    LABELS "python"
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;IBRSIM_BINARY=$<TARGET_FILE:ibrsim>;IBRSIM_SOURCE_DIR=${CMAKE_SOURCE_DIR};MPLBACKEND=Agg")
endif()
# The comply report in a real browser (issue #28): Debian's chromium, headless.
if(Python_EXECUTABLE)
  add_test(NAME browser.comply_report
           COMMAND ${Python_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider
                   ${CMAKE_SOURCE_DIR}/tests/browser)
  set_tests_properties(browser.comply_report PROPERTIES
    LABELS "browser"
    ENVIRONMENT "IBRSIM_BINARY=$<TARGET_FILE:ibrsim>;IBRSIM_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endif()

# Independent peers (tests/peers/): the EMT engine against ngspice on the netlist `ibrsim export`
# writes, the RMS engine against SciPy's solve_ivp on the ideal converter of eq. (13). Not in the
# sanitizer run's selection (unit|cli|robustness); ngspice's part is skipped, saying so, only
# where ngspice is not installed (scripts/install-deps.sh installs it).
foreach(peer ngspice scipy_rms)
  add_test(NAME peers.${peer}
           COMMAND ${Python_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider
                   ${CMAKE_SOURCE_DIR}/tests/peers/test_${peer}.py)
  set_tests_properties(peers.${peer} PROPERTIES
    LABELS "reference;peers"
    ENVIRONMENT "PYTHONPATH=${CMAKE_SOURCE_DIR}/tests/peers;IBRSIM_BINARY=$<TARGET_FILE:ibrsim>;IBRSIM_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endforeach()

# Robustness: mutated case files through the reader, the analysis and both engines.
add_executable(ibrsim_robustness_tests robustness/test_mutated_scenarios.cc)
target_link_libraries(ibrsim_robustness_tests PRIVATE ibrsim_lib GTest::gtest_main)
target_compile_definitions(ibrsim_robustness_tests PRIVATE IBRSIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
ibrsim_set_warnings(ibrsim_robustness_tests)
gtest_discover_tests(ibrsim_robustness_tests NO_PRETTY_VALUES TEST_PREFIX "robustness." PROPERTIES LABELS "robustness")

# The layers of the library include only downwards (docs/ARCHITECTURE.md).
add_test(NAME layers.include_order
         COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/layers)
set_tests_properties(layers.include_order PROPERTIES LABELS "layers;quick")
add_subdirectory(fuzz)

# The sweep over MPI ranks, with mpirun -n 2 on this machine (not under the sanitizers).
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  add_test(NAME mpi.sweep_two_ranks
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/test_mpi_sweep.sh $<TARGET_FILE:ibrsim>
                   ${MPIEXEC_EXECUTABLE} ${CMAKE_SOURCE_DIR})
  set_tests_properties(mpi.sweep_two_ranks PROPERTIES LABELS "mpi" TIMEOUT 900)
endif()

# One library, one folder per layer (DESIGN.md). Layers depend only downwards:
# core <- network, control <- devices <- io, analysis.
add_library(ibrsim_lib
  core/error.cc
  core/roots.cc
  core/text.cc
  network/network.cc
  network/thevenin.cc
  control/lvrt.cc
  control/pll.cc
  devices/gfl_converter.cc
  devices/induction_motor.cc
  io/toml_reader.cc
  io/overrides.cc
  io/scenario.cc
  io/csv.cc
  io/comtrade.cc
  api/reports.cc
  analysis/ideal_converter.cc
  analysis/coupling.cc
  analysis/analyze.cc
  analysis/metrics.cc
  analysis/pll_plane.cc
  analysis/domain.cc
  analysis/grid_codes.cc
  analysis/cct.cc
  analysis/simulate.cc
  rms/dense_lu.cc
  rms/ports.cc
  rms/steady_state.cc
  rms/rms_model.cc
  rms/rms_engine.cc
  emt/circuit.cc
  emt/emt_engine.cc
)
target_include_directories(ibrsim_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(ibrsim_lib SYSTEM PRIVATE ${KLU_INCLUDE_DIR})
# Linked into the Python extension as well.
set_target_properties(ibrsim_lib PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(ibrsim_lib PUBLIC Eigen3::Eigen tomlplusplus::tomlplusplus fmt::fmt
                                        nlohmann_json::nlohmann_json Threads::Threads
                                 PRIVATE SUNDIALS::ida_shared SUNDIALS::nvecserial_shared
                                         SUNDIALS::sunmatrixdense_shared
                                         SUNDIALS::sunlinsoldense_shared ${KLU_LIBRARY})
ibrsim_set_warnings(ibrsim_lib)

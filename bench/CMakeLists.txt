add_executable(ibrsim_bench bench_rms.cc bench_analysis.cc bench_sweep.cc bench_powerflow.cc
                            bench_emt_steps.cc bench_comply.cc
                            bench_emt_scale.cc
                            bench_smallsignal.cc)
target_link_libraries(ibrsim_bench PRIVATE ibrsim_lib benchmark::benchmark)
target_compile_definitions(ibrsim_bench PRIVATE IBRSIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                               IBRSIM_BINARY="$<TARGET_FILE:ibrsim>")
add_dependencies(ibrsim_bench ibrsim)
ibrsim_set_warnings(ibrsim_bench)

add_executable(ibrsim_bench bench_rms.cc bench_analysis.cc bench_sweep.cc)
target_link_libraries(ibrsim_bench PRIVATE ibrsim_lib benchmark::benchmark)
target_compile_definitions(ibrsim_bench PRIVATE IBRSIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
ibrsim_set_warnings(ibrsim_bench)

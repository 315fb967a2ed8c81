add_executable(ibrsim main.cc)
target_link_libraries(ibrsim PRIVATE ibrsim_lib CLI11::CLI11)
ibrsim_set_warnings(ibrsim)

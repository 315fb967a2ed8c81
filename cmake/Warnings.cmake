# Warning flags for every ibrsim target. IBRSIM_WERROR turns them into errors (CI sets it).
function(ibrsim_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion)
  if(IBRSIM_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

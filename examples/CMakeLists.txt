# Command-line tools and examples. Each is one translation unit.
function(r4d_add_tool name source)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE r4d::r4d r4d_build_flags)
endfunction()

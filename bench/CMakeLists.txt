# Google Benchmark binaries (speed is measured here, never in unit tests).
function(r4d_add_benchmark name source)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE r4d::r4d r4d_build_flags benchmark::benchmark)
endfunction()

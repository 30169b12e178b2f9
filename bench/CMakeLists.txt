# Google Benchmark binaries (speed is measured here, never in unit tests): bench_<name> from
# <name>.cpp, built once the source exists.
foreach(name nn cnn roi sim head stream)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp)
        add_executable(bench_${name} ${name}.cpp)
        target_link_libraries(bench_${name} PRIVATE r4d::r4d r4d::sim r4d_build_flags benchmark::benchmark)
    endif()
endforeach()

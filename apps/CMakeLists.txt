# The installed commands, one folder each; apps/common/ holds what they share. Their binaries go
# to <build>/bin, the layout they have installed (bin/ beside share/r4d/models).
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
function(r4d_add_app name)
    add_executable(${name} ${ARGN})
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${name} PRIVATE r4d::r4d r4d::sim r4d::baselines r4d_build_flags)
endfunction()

# The `r4d` command's target is r4d_cli (the library is `r4d`).
r4d_add_app(r4d_cli r4d/r4d.cpp)
set_target_properties(r4d_cli PROPERTIES OUTPUT_NAME r4d)
# Where `r4d --model NAME` finds the bundled models when it runs from the build tree (installed,
# it finds share/r4d/models beside its bin/).
target_compile_definitions(r4d_cli PRIVATE R4D_SOURCE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
r4d_add_app(r4d-sim r4d-sim/r4d_sim.cpp)
r4d_add_app(r4d-kitti r4d-kitti/r4d_kitti.cpp)
# r4d-reproduce, split by job (its translation units build in parallel).
r4d_add_app(r4d-reproduce r4d-reproduce/main.cpp r4d-reproduce/reproduce.cpp r4d-reproduce/demo.cpp
            r4d-reproduce/sim_tables.cpp r4d-reproduce/kitti.cpp)
install(TARGETS r4d_cli r4d-kitti r4d-sim r4d-reproduce)

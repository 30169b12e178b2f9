# Command-line tools and examples, one translation unit each: tool name -> source file
# (r4d-kitti -> r4d_kitti.cpp). The `r4d` command's target is r4d_cli (the library is `r4d`).
foreach(tool r4d_cli r4d-kitti r4d-sim r4d-reproduce custom_reference)
    string(REPLACE "-" "_" source ${tool})
    if(tool STREQUAL "r4d_cli")
        set(source r4d)
    endif()
    add_executable(${tool} ${source}.cpp)
    target_link_libraries(${tool} PRIVATE r4d::r4d r4d::sim r4d::baselines r4d_build_flags)
endforeach()
set_target_properties(r4d_cli PROPERTIES OUTPUT_NAME r4d)
# Where `r4d --model NAME` finds the bundled models when it runs from the build tree (installed,
# it finds share/r4d/models beside its bin/).
target_compile_definitions(r4d_cli PRIVATE R4D_SOURCE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
install(TARGETS r4d_cli r4d-kitti r4d-sim r4d-reproduce)

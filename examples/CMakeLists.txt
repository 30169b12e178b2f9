# Command-line tools and examples, one translation unit each: tool name -> source file
# (r4d-kitti -> r4d_kitti.cpp). A tool is built once its source exists.
foreach(tool r4d-kitti r4d-sim r4d-reproduce custom_reference)
    string(REPLACE "-" "_" source ${tool})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${source}.cpp)
        add_executable(${tool} ${source}.cpp)
        target_link_libraries(${tool} PRIVATE r4d::r4d r4d::sim r4d::baselines r4d_build_flags)
    endif()
endforeach()

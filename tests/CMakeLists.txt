# Few test executables, one per layer group, each built from several translation units that share
# one doctest main (built once). Each folder's CMakeLists.txt lists its sources.
add_library(r4d_test_main STATIC main.cpp)
target_link_libraries(r4d_test_main PUBLIC r4d::r4d r4d_build_flags doctest::doctest)
target_compile_definitions(r4d_test_main PUBLIC
    R4D_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    R4D_KITTI_DIR="${R4D_KITTI_DIR}")

# r4d_add_test(name source...): one doctest executable, registered with CTest.
function(r4d_add_test name)
    add_executable(${name} ${ARGN})
    target_link_libraries(${name} PRIVATE r4d_test_main)
    add_test(NAME ${name} COMMAND ${name})
endfunction()

foreach(dir core nn cnn estimator sim references baselines reliability parity reproduce)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
        add_subdirectory(${dir})
    endif()
endforeach()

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

foreach(dir core nn cnn estimator sim references baselines reliability parity reproduce tools examples)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
        add_subdirectory(${dir})
    endif()
endforeach()

# Every public header compiles on its own (it includes what it uses): one translation unit per
# header, built with the tests, at -O0 since only the compiling matters. The headers of r4d::sim
# (Cairo) and r4d::baselines (libsvm) get those targets; every other header gets r4d::r4d alone,
# as an installed r4d's consumer would.
# R4D_HEADER_CHECK=OFF leaves it out (the sanitizer build: the check is the same there).
if(R4D_HEADER_CHECK)
    file(GLOB_RECURSE r4d_public_headers RELATIVE ${PROJECT_SOURCE_DIR}/include CONFIGURE_DEPENDS
         ${PROJECT_SOURCE_DIR}/include/r4d/*.hpp)
    set(r4d_cairo_headers r4d/sim/render.hpp r4d/sim/frame.hpp r4d/sim/sensors.hpp r4d/sim/dataset.hpp
        r4d/sim/ground.hpp r4d/sim/sequence.hpp)
    set(r4d_libsvm_headers r4d/baselines/svr.hpp r4d/experiments/kitti_protocol.hpp)
    foreach(part core sim baselines)
        set(r4d_header_check_${part})
    endforeach()
    foreach(header ${r4d_public_headers})
        string(MAKE_C_IDENTIFIER ${header} name)
        set(source ${CMAKE_CURRENT_BINARY_DIR}/header_check/${name}.cpp)
        file(GENERATE OUTPUT ${source} CONTENT "#include <${header}>\n")
        if(header IN_LIST r4d_cairo_headers)
            list(APPEND r4d_header_check_sim ${source})
        elseif(header IN_LIST r4d_libsvm_headers)
            list(APPEND r4d_header_check_baselines ${source})
        else()
            list(APPEND r4d_header_check_core ${source})
        endif()
    endforeach()
    foreach(part core sim baselines)
        add_library(r4d_header_check_${part} OBJECT ${r4d_header_check_${part}})
        target_compile_options(r4d_header_check_${part} PRIVATE -O0)
    endforeach()
    target_link_libraries(r4d_header_check_core PRIVATE r4d::r4d r4d_build_flags)
    target_link_libraries(r4d_header_check_sim PRIVATE r4d::sim r4d_build_flags)
    target_link_libraries(r4d_header_check_baselines PRIVATE r4d::baselines r4d_build_flags)
endif()

# oneDNN's package config needs OpenCL, which Debian's libdnnl-dev does not pull in: with OpenCL
# made unfindable, R4D_ONEDNN=AUTO still configures (oneDNN off, and why), and ON stops with the
# packages to install (cmake/r4dDependencies.cmake).
if(R4D_HAVE_ONEDNN)
    set(r4d_bare -S ${PROJECT_SOURCE_DIR} -DCMAKE_DISABLE_FIND_PACKAGE_OpenCL=ON
        -DR4D_BUILD_TESTS=OFF -DR4D_BUILD_APPS=OFF -DR4D_BUILD_EXAMPLES=OFF -DR4D_BUILD_BENCHMARKS=OFF)
    add_test(NAME configure_without_opencl_auto
             COMMAND ${CMAKE_COMMAND} ${r4d_bare} -B ${CMAKE_CURRENT_BINARY_DIR}/no_opencl_auto -DR4D_ONEDNN=AUTO)
    set_tests_properties(configure_without_opencl_auto PROPERTIES
        PASS_REGULAR_EXPRESSION "r4d: oneDNN off: its package config needs OpenCL.*Generating done"
        FAIL_REGULAR_EXPRESSION "CMake Error" LABELS configure)
    add_test(NAME configure_without_opencl_on
             COMMAND ${CMAKE_COMMAND} -DEXPECT=1 "-DSTDERR=R4D_ONEDNN=ON, but its package config needs OpenCL.*ocl-icd-opencl-dev.*opencl-headers"
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/core/expect_exit.cmake --
                     ${CMAKE_COMMAND} ${r4d_bare} -B ${CMAKE_CURRENT_BINARY_DIR}/no_opencl_on -DR4D_ONEDNN=ON)
    set_tests_properties(configure_without_opencl_on PROPERTIES LABELS configure)
endif()

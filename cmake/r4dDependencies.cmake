# The optional parts' own dependencies, found the same way by r4d's build and by an installed
# r4d's package config: Cairo (the synthetic world's renderer, r4d::sim) and libsvm (the SVR
# baseline, r4d::baselines). Each function sets <VAR> to TRUE when the imported target exists.
include_guard(GLOBAL)

function(r4d_find_cairo var)
    if(NOT TARGET PkgConfig::CAIRO)
        find_package(PkgConfig QUIET)
        if(PkgConfig_FOUND)
            pkg_check_modules(CAIRO QUIET IMPORTED_TARGET GLOBAL cairo)
        endif()
    endif()
    if(TARGET PkgConfig::CAIRO)
        set(${var} TRUE PARENT_SCOPE)
    else()
        set(${var} FALSE PARENT_SCOPE)
    endif()
endfunction()

function(r4d_find_libsvm var)
    if(NOT TARGET r4d::libsvm)
        find_path(R4D_LIBSVM_INCLUDE_DIR svm.h PATH_SUFFIXES libsvm)
        find_library(R4D_LIBSVM_LIBRARY NAMES svm)
        if(R4D_LIBSVM_INCLUDE_DIR AND R4D_LIBSVM_LIBRARY)
            add_library(r4d::libsvm UNKNOWN IMPORTED GLOBAL)
            set_target_properties(r4d::libsvm PROPERTIES IMPORTED_LOCATION "${R4D_LIBSVM_LIBRARY}"
                                  INTERFACE_INCLUDE_DIRECTORIES "${R4D_LIBSVM_INCLUDE_DIR}")
        endif()
    endif()
    if(TARGET r4d::libsvm)
        set(${var} TRUE PARENT_SCOPE)
    else()
        set(${var} FALSE PARENT_SCOPE)
    endif()
endfunction()

# oneDNN (Debian's libdnnl-dev) for the trunk's oneDNN inference and the bf16 ROI FCs. Debian's
# package config loads OpenCL (its GPU runtime) with find_package(OpenCL REQUIRED), yet the package
# does not depend on OpenCL's -dev packages; an error inside a package config stops the whole
# configure and cannot be caught. So the config is first tried in a throwaway project (a child
# cmake that configures, compiles and links a one-line program), and loaded here only if that works.
#   r4d_find_onednn(<AUTO|ON|OFF> <var>): <var> is TRUE and r4d::onednn (R4D_HAVE_ONEDNN, oneDNN,
#   libgomp) exists when oneDNN is usable; AUTO says in one status line why not, ON stops with it.
function(r4d_find_onednn mode var)
    set(${var} FALSE PARENT_SCOPE)
    if(TARGET r4d::onednn)
        set(${var} TRUE PARENT_SCOPE)
        return()
    elseif(mode STREQUAL "OFF")
        message(STATUS "r4d: oneDNN off (R4D_ONEDNN=OFF)")
        return()
    elseif(NOT mode MATCHES "^(AUTO|ON)$")
        message(FATAL_ERROR "r4d: R4D_ONEDNN is '${mode}'; it takes AUTO, ON or OFF")
    endif()
    set(probe ${CMAKE_BINARY_DIR}/CMakeFiles/r4d_onednn_probe)
    file(WRITE ${probe}/src/CMakeLists.txt
        "cmake_minimum_required(VERSION 3.21)\nproject(r4d_onednn_probe LANGUAGES CXX)\n"
        "find_package(dnnl 2.6 CONFIG REQUIRED)\nadd_executable(probe probe.cpp)\n"
        "target_link_libraries(probe PRIVATE DNNL::dnnl)\n")
    file(WRITE ${probe}/src/probe.cpp
        "#include <oneapi/dnnl/dnnl.hpp>\nint main() { return dnnl::version()->major > 0 ? 0 : 1; }\n")
    # What decides where packages are found travels into the probe.
    set(flags)
    foreach(v CMAKE_CXX_COMPILER CMAKE_PREFIX_PATH CMAKE_FIND_ROOT_PATH CMAKE_MODULE_PATH dnnl_DIR
              OpenCL_INCLUDE_DIR OpenCL_LIBRARY CMAKE_DISABLE_FIND_PACKAGE_OpenCL CMAKE_DISABLE_FIND_PACKAGE_dnnl)
        if(DEFINED ${v})
            list(JOIN ${v} "\\;" value)
            list(APPEND flags "-D${v}=${value}")
        endif()
    endforeach()
    execute_process(COMMAND ${CMAKE_COMMAND} -S ${probe}/src -B ${probe}/build -G ${CMAKE_GENERATOR} ${flags}
                    RESULT_VARIABLE rc OUTPUT_VARIABLE log ERROR_VARIABLE log)
    if(rc EQUAL 0)
        execute_process(COMMAND ${CMAKE_COMMAND} --build ${probe}/build
                        RESULT_VARIABLE rc OUTPUT_VARIABLE build_log ERROR_VARIABLE build_log)
        string(APPEND log "${build_log}")
    endif()
    set(why "")
    if(rc EQUAL 0)
        find_library(R4D_GOMP_LIBRARY NAMES gomp libgomp.so.1)
        if(NOT R4D_GOMP_LIBRARY)
            set(why "libgomp was not found (Debian: libgomp1)")
        endif()
    elseif(log MATCHES "provided by \"dnnl\"|module dnnl called")
        set(why "oneDNN was not found (Debian: libdnnl-dev)")
    elseif(log MATCHES "OpenCL")
        set(why "its package config needs OpenCL (Debian: ocl-icd-opencl-dev opencl-headers)")
    else()
        file(WRITE ${probe}/probe.log "${log}")
        set(why "oneDNN's package config could not be used (${probe}/probe.log)")
    endif()
    if(why)
        if(mode STREQUAL "ON")
            message(FATAL_ERROR "r4d: R4D_ONEDNN=ON, but ${why}")
        endif()
        message(STATUS "r4d: oneDNN off: ${why}")
        return()
    endif()
    find_package(dnnl 2.6 CONFIG REQUIRED)
    add_library(r4d::onednn INTERFACE IMPORTED GLOBAL)
    # oneDNN's CPU runtime is OpenMP (libgomp), whose thread count r4d sets per call
    # (include/r4d/nn/onednn.hpp), so libgomp is linked directly too.
    set_target_properties(r4d::onednn PROPERTIES INTERFACE_COMPILE_DEFINITIONS R4D_HAVE_ONEDNN
                          INTERFACE_LINK_LIBRARIES "DNNL::dnnl;${R4D_GOMP_LIBRARY}")
    message(STATUS "r4d: oneDNN on (${dnnl_VERSION}, R4D_ONEDNN=${mode})")
    set(${var} TRUE PARENT_SCOPE)
endfunction()

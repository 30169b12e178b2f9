cmake_minimum_required(VERSION 3.21)
project(r4d VERSION 0.1.0 DESCRIPTION "Long-range distance estimation with reference objects (R4D)" LANGUAGES CXX)

option(R4D_BUILD_TESTS "Build the r4d test suite" ${PROJECT_IS_TOP_LEVEL})
option(R4D_BUILD_APPS "Build the installed commands (apps/: r4d, r4d-sim, r4d-kitti, r4d-reproduce) and the Python module" ${PROJECT_IS_TOP_LEVEL})
option(R4D_BUILD_EXAMPLES "Build the examples (examples/)" ${PROJECT_IS_TOP_LEVEL})
option(R4D_BUILD_BENCHMARKS "Build the r4d Google Benchmark binaries" ${PROJECT_IS_TOP_LEVEL})
option(R4D_HEADER_CHECK "With the tests: compile every public header on its own (one build of CI's is enough)" ON)
option(R4D_FUZZ "Build the libFuzzer harnesses fuzz_<name> (needs clang)" OFF)
option(R4D_OPENMP "Build r4d's own executables with OpenMP (Eigen's GEMM threads; R4D_THREADS sets the count)" OFF)
set(R4D_ONEDNN AUTO CACHE STRING
    "oneDNN (Debian's libdnnl-dev) for the trunk's fp32/bf16 inference and bf16 ROI FCs: AUTO (when found), ON, OFF")
set_property(CACHE R4D_ONEDNN PROPERTY STRINGS AUTO ON OFF)
option(R4D_NATIVE "Compile r4d's own executables with -march=native" ${PROJECT_IS_TOP_LEVEL})
set(R4D_KITTI_DIR "${PROJECT_SOURCE_DIR}/../shared/data/kitti" CACHE PATH
    "Root of the full KITTI train-split labels (tests that need it skip when it is absent)")

# include/r4d/version.hpp states the same version (a header-only library has no configured header).
file(STRINGS include/r4d/version.hpp r4d_version_line REGEX "^#define R4D_VERSION_STRING ")
if(NOT r4d_version_line STREQUAL "#define R4D_VERSION_STRING \"${PROJECT_VERSION}\"")
    message(FATAL_ERROR "include/r4d/version.hpp says ${r4d_version_line}, the project ${PROJECT_VERSION}")
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(xtensor REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PNG REQUIRED)
find_package(ZLIB REQUIRED)

add_library(r4d INTERFACE)
add_library(r4d::r4d ALIAS r4d)
target_include_directories(r4d INTERFACE
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(r4d INTERFACE cxx_std_20)
target_link_libraries(r4d INTERFACE Eigen3::Eigen xtensor nlohmann_json::nlohmann_json PNG::PNG ZLIB::ZLIB)

# oneDNN (optional, cmake/r4dDependencies.cmake): linked only in the build tree; an installed r4d's
# package config finds it again on the consumer's machine, and goes without it where it cannot.
include(cmake/r4dDependencies.cmake)
r4d_find_onednn(${R4D_ONEDNN} R4D_HAVE_ONEDNN)
if(R4D_HAVE_ONEDNN)
    target_link_libraries(r4d INTERFACE $<BUILD_INTERFACE:r4d::onednn>)
endif()

# Optional parts with dependencies of their own: the synthetic world renders with Cairo, the SVR
# baseline uses libsvm. Link r4d::sim or r4d::baselines only where those headers are included
# (tests/CMakeLists.txt checks that every other header compiles with r4d::r4d alone).
include(cmake/r4dDependencies.cmake)
r4d_find_cairo(R4D_HAVE_CAIRO)
r4d_find_libsvm(R4D_HAVE_LIBSVM)
if(NOT R4D_HAVE_CAIRO OR NOT R4D_HAVE_LIBSVM)
    message(FATAL_ERROR "r4d's build needs Cairo and libsvm (tools/install-deps.sh installs them)")
endif()
add_library(r4d_sim INTERFACE)
add_library(r4d::sim ALIAS r4d_sim)
set_target_properties(r4d_sim PROPERTIES EXPORT_NAME sim)
target_link_libraries(r4d_sim INTERFACE r4d PkgConfig::CAIRO)
add_library(r4d_baselines INTERFACE)
add_library(r4d::baselines ALIAS r4d_baselines)
set_target_properties(r4d_baselines PROPERTIES EXPORT_NAME baselines)
target_link_libraries(r4d_baselines INTERFACE r4d r4d::libsvm)

# -march=native for a consumer's targets (exported as r4d::native): r4d's kernels are templates
# compiled in the consumer's translation units, so its flags decide their speed.
add_library(r4d_native INTERFACE)
add_library(r4d::native ALIAS r4d_native)
set_target_properties(r4d_native PROPERTIES EXPORT_NAME native)
target_compile_options(r4d_native INTERFACE -march=native)

# Flags for r4d's own executables (tests, tools, benchmarks); consumers choose their own.
add_library(r4d_build_flags INTERFACE)
target_compile_options(r4d_build_flags INTERFACE -Wall -Wextra -Wno-unused-parameter $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>
    $<$<BOOL:${R4D_NATIVE}>:-march=native>)
if(R4D_OPENMP)
    find_package(OpenMP REQUIRED)
    target_link_libraries(r4d_build_flags INTERFACE OpenMP::OpenMP_CXX)
endif()

# Commands and examples first: tests refer to their targets.
if(R4D_BUILD_APPS)
    add_subdirectory(apps)
endif()
if(R4D_BUILD_EXAMPLES)
    add_subdirectory(examples)
endif()
if(R4D_BUILD_TESTS)
    enable_testing()
    find_package(doctest REQUIRED)
    add_subdirectory(tests)
endif()
# The Python module (python/CMakeLists.txt: R4D_PYTHON AUTO, ON or OFF), with the commands.
if(R4D_BUILD_APPS)
    add_subdirectory(python)
endif()
if(R4D_FUZZ)
    add_subdirectory(fuzz)
endif()
if(R4D_BUILD_BENCHMARKS)
    find_package(benchmark REQUIRED)
    add_subdirectory(bench)
endif()

# Install: headers, the exported target and a package config, so that
# find_package(r4d CONFIG REQUIRED) + target_link_libraries(app PRIVATE r4d::r4d) works.
install(DIRECTORY include/r4d DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS r4d r4d_native EXPORT r4dTargets)
install(TARGETS r4d_sim EXPORT r4dSimTargets)
install(TARGETS r4d_baselines EXPORT r4dBaselinesTargets)
foreach(set r4dTargets r4dSimTargets r4dBaselinesTargets)
    install(EXPORT ${set} NAMESPACE r4d:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/r4d)
endforeach()
# The bundled trained models (models/README.md), found by `r4d --model NAME`.
install(DIRECTORY models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/r4d/models)
configure_package_config_file(cmake/r4dConfig.cmake.in ${PROJECT_BINARY_DIR}/r4dConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/r4d)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/r4dConfigVersion.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/r4dConfig.cmake ${PROJECT_BINARY_DIR}/r4dConfigVersion.cmake
              cmake/r4dDependencies.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/r4d)

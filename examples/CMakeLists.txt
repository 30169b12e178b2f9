# Small programs a user copies: each builds against the installed package alone. This file works
# two ways:
#   inside r4d's build (R4D_BUILD_EXAMPLES, add_subdirectory from the top CMakeLists.txt), where
#   r4d::r4d and r4d::sim are targets of the build;
#   as a project of its own against an installed r4d (what tests/examples checks):
#     cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<r4d's install prefix>
#     cmake --build build-examples && build-examples/train_save_reload
cmake_minimum_required(VERSION 3.21)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)  # configured on its own
    project(r4d_examples LANGUAGES CXX)
    if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
        set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)  # the examples train: optimise
    endif()
    find_package(r4d CONFIG REQUIRED COMPONENTS sim)
    # r4d's kernels are templates compiled here, so this project's flags decide their speed.
    set(r4d_example_flags r4d::native)
else()
    set(r4d_example_flags r4d_build_flags)
endif()

# name, then the r4d targets it links (r4d::sim: examples that write a synthetic world)
function(r4d_example name)
    add_executable(${name} ${name}.cpp)
    target_link_libraries(${name} PRIVATE ${ARGN} ${r4d_example_flags})
endfunction()

r4d_example(custom_reference r4d::r4d)            # a user's own reference type and source
r4d_example(train_save_reload r4d::sim)           # compose, train, save, reload, compare
r4d_example(detector_targets r4d::sim)            # a detector's boxes as targets
r4d_example(ablation_fusion r4d::sim)             # mean against attention fusion
r4d_example(ablation_pair_features r4d::sim)      # geo-distance against ratio pair features
r4d_example(ablation_relative_head r4d::sim)      # with and without the relative head


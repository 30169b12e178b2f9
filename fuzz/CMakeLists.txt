# libFuzzer harnesses, one executable fuzz_<name> per parser or entry point (R4D_FUZZ=ON, clang).
# Run them with fuzz/run.sh; docs/reliability.md says how to run longer.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "R4D_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

set(R4D_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
foreach(name kitti_labels kitti_calib kitti_tracking image_sets safetensors npy predict)
    add_executable(fuzz_${name} ${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE r4d::r4d r4d_build_flags)
    target_compile_options(fuzz_${name} PRIVATE ${R4D_FUZZ_FLAGS} -O1 -Wno-unknown-warning-option)
    target_link_options(fuzz_${name} PRIVATE ${R4D_FUZZ_FLAGS})
endforeach()

# The commands' argument vectors: the one parser (apps/common/args.hpp) over each command's
# declarations (apps/<command>/args.hpp), without the commands' sources.
add_executable(fuzz_tool_args tool_args.cpp)
target_include_directories(fuzz_tool_args PRIVATE ${PROJECT_SOURCE_DIR}/apps)
target_link_libraries(fuzz_tool_args PRIVATE r4d::r4d r4d_build_flags)
target_compile_options(fuzz_tool_args PRIVATE ${R4D_FUZZ_FLAGS} -O1 -Wno-unknown-warning-option)
target_link_options(fuzz_tool_args PRIVATE ${R4D_FUZZ_FLAGS})

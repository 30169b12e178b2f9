# A tiny project that uses an installed r4d, as a user would (run by .ci/run):
#   consumer ROOT DIR        loads a KITTI root, trains geometry-only R4D a few steps, saves,
#                            reloads in a new estimator and predicts (r4d::r4d, r4d::native); the
#                            named compositions compiled once, in models.cpp (R4D_EXTERN_MODELS)
#   consumer_parts DIR       writes a small synthetic world, loads it and fits the SVR baseline
#                            (r4d::sim, r4d::baselines: Cairo and libsvm through r4d's package)
cmake_minimum_required(VERSION 3.21)
project(r4d_consumer LANGUAGES CXX)
find_package(r4d CONFIG REQUIRED COMPONENTS sim baselines)
add_executable(consumer main.cpp models.cpp)
target_link_libraries(consumer PRIVATE r4d::r4d r4d::native)
target_compile_definitions(consumer PRIVATE R4D_EXTERN_MODELS)
add_executable(consumer_parts parts.cpp)
target_link_libraries(consumer_parts PRIVATE r4d::sim r4d::baselines)

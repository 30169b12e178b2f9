# A tiny project that uses an installed r4d, as a user would (run by .ci/run).
cmake_minimum_required(VERSION 3.21)
project(r4d_consumer LANGUAGES CXX)
find_package(r4d CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE r4d::r4d)

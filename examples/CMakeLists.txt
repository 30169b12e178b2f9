# Small programs a user copies: each builds against the installed package alone
# (find_package(r4d) in a project of its own; tests/examples builds them against an install).
add_executable(custom_reference custom_reference.cpp)
target_link_libraries(custom_reference PRIVATE r4d::r4d r4d_build_flags)

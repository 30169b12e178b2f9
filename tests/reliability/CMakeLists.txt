r4d_add_test(r4d_test_reliability
    bad_inputs.cpp
    atomic_and_determinism.cpp
    args.cpp)
# args.cpp: the commands' argument parser (apps/common/args.hpp) and their declarations.
target_include_directories(r4d_test_reliability PRIVATE ${PROJECT_SOURCE_DIR}/apps)

# The tools under hostile inputs: exit status, one line, seconds, bounded memory.
if(TARGET r4d_cli)
    add_test(NAME tools_bad_inputs
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools_bad_inputs.sh $<TARGET_FILE_DIR:r4d-kitti> ${PROJECT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/tools_bad_inputs)
    set_tests_properties(tools_bad_inputs PROPERTIES TIMEOUT 300)
endif()

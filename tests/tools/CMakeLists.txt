# The `r4d` command on the repository's KITTI sample, and the bundled model's recorded metrics.
if(TARGET r4d_cli)
    add_test(NAME r4d_command_sample
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/r4d_command.sh $<TARGET_FILE:r4d_cli> ${PROJECT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/command)
    add_test(NAME r4d_bundled_model
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bundled_model.sh $<TARGET_FILE:r4d_cli> ${PROJECT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/bundled)
endif()
# The `r4d` command on a tracking root of a few synthetic drives (geometry-temporal, streamed).
if(TARGET r4d_cli AND TARGET r4d-sim)
    add_test(NAME r4d_command_tracking
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/r4d_tracking.sh $<TARGET_FILE:r4d_cli> $<TARGET_FILE:r4d-sim>
                     ${CMAKE_CURRENT_BINARY_DIR}/tracking)
endif()

r4d_add_test(r4d_test_sim
    geometry.cpp
    rendering.cpp
    dataset.cpp
    sequence.cpp)
target_link_libraries(r4d_test_sim PRIVATE r4d::sim)

# The tool's usage errors exit with status 2.
if(TARGET r4d-sim)
    add_test(NAME r4d_sim_usage_error
        COMMAND sh -c "\"$<TARGET_FILE:r4d-sim>\" --frames 3 --bogus 1; test $? -eq 2")
    # Single frames or drives, not both; --length belongs to drives.
    add_test(NAME r4d_sim_frames_or_sequences
        COMMAND sh -c "\"$<TARGET_FILE:r4d-sim>\" --out x --frames 3 --sequences 2 --seed 1 --lighting day; test $? -eq 2 && \"$<TARGET_FILE:r4d-sim>\" --out x --frames 3 --length 4 --seed 1 --lighting day; test $? -eq 2")
endif()

r4d_add_test(r4d_test_core
    core_types.cpp
    kitti_io.cpp
    tracking_io.cpp
    png.cpp
    data_builder.cpp
    metrics.cpp)
target_include_directories(r4d_test_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)

# r4d-kitti on the bundled sample, and its exit codes.
if(TARGET r4d-kitti)
    add_test(NAME r4d_kitti_stats_sample
        COMMAND r4d-kitti stats --root ${PROJECT_SOURCE_DIR}/data/kitti_sample --split sample)
    # Counted independently with awk over data/kitti_sample/label_2.
    set_tests_properties(r4d_kitti_stats_sample PROPERTIES
        PASS_REGULAR_EXPRESSION "\"images\": 12,.*\"targets\": 18,.*\"references\": 19,")

    set(expect_exit ${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake)
    set(sample --root ${PROJECT_SOURCE_DIR}/data/kitti_sample --split sample)
    foreach(case
            "no_command"
            "unknown_command:frobnicate"
            "missing_root:stats;--split;sample"
            "unknown_option:stats;--root;x;--split;y;--colour;red"
            "missing_value:stats;--root"
            "bad_cutoff:stats;${sample};--cutoff;-3"
            "empty_class:stats;${sample};--classes;Car,,Van")
        string(REPLACE ":" ";" parts "${case}")
        list(POP_FRONT parts name)
        add_test(NAME r4d_kitti_usage_${name}
            COMMAND ${CMAKE_COMMAND} -DEXPECT=2 "-DSTDERR=\\(r4d-kitti( stats)? --help\\)" -P ${expect_exit} -- $<TARGET_FILE:r4d-kitti> ${parts})
    endforeach()
    add_test(NAME r4d_kitti_bad_root_exits_1
        COMMAND ${CMAKE_COMMAND} -DEXPECT=1 -DSTDERR=not\ a\ folder -P ${expect_exit} --
                $<TARGET_FILE:r4d-kitti> stats --root ${CMAKE_CURRENT_BINARY_DIR}/no_such_root --split train)
    # Drive-disjoint folds of the sample (20 frames of 20 drives), written and reported.
    add_test(NAME r4d_kitti_splits_sample
        COMMAND r4d-kitti splits --root ${PROJECT_SOURCE_DIR}/data/kitti_sample --split sample --folds 2
                --out ${CMAKE_CURRENT_BINARY_DIR}/sample_folds)
    set_tests_properties(r4d_kitti_splits_sample PROPERTIES
        PASS_REGULAR_EXPRESSION "\"frames\": 20,.*\"groups\": 20,.*\"frames\": 10,.*\"frames\": 10,.*\"every_fifth_id_split\"")
    add_test(NAME r4d_kitti_splits_bad_folds_exits_2
        COMMAND ${CMAKE_COMMAND} -DEXPECT=2 -DSTDERR=--folds -P ${expect_exit} --
                $<TARGET_FILE:r4d-kitti> splits ${sample} --out ${CMAKE_CURRENT_BINARY_DIR}/x --folds 1)
    add_test(NAME r4d_kitti_help COMMAND r4d-kitti --help)
    set_tests_properties(r4d_kitti_help PROPERTIES PASS_REGULAR_EXPRESSION "usage: r4d-kitti stats")
endif()

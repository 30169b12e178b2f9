r4d_add_test(r4d_test_estimator
    estimator.cpp
    image_estimator.cpp
    uncertainty.cpp
    model_file.cpp
    allocation_counter.cpp)
target_link_libraries(r4d_test_estimator PRIVATE r4d::sim)  # the Stream test writes a drive

# Compile-fail checks: a wrong component must fail with one line that names the concept.
foreach(case IN ITEMS "not_a_fusion_policy;r4d::FusionPolicy" "not_an_edge_extractor;r4d::EdgeExtractor"
                      "not_a_distance_head;r4d::DistanceHead")
    list(GET case 0 name)
    list(GET case 1 concept)
    add_executable(compile_fail_${name} EXCLUDE_FROM_ALL compile_fail/${name}.cpp)
    target_link_libraries(compile_fail_${name} PRIVATE r4d::r4d)
    add_test(NAME compile_fail_${name}
             COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target compile_fail_${name})
    set_tests_properties(compile_fail_${name} PROPERTIES
        PASS_REGULAR_EXPRESSION "does not satisfy ${concept}")
endforeach()

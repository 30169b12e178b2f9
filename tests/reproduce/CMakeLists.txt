# Quick runs of the reproduction tool: they train for real on small sizes and r4d-reproduce
# itself checks the numbers for sanity (finite, in range, R4D not worse than Zhu).
if(TARGET r4d-reproduce)
    set(out ${CMAKE_CURRENT_BINARY_DIR})
    add_test(NAME reproduce_demo_quick COMMAND r4d-reproduce demo --quick --out ${out}/demo)
    add_test(NAME reproduce_world_quick
             COMMAND r4d-sim --out ${out}/world --frames 150 --seed 5 --lighting mixed --size 320x96)
    set_tests_properties(reproduce_world_quick PROPERTIES FIXTURES_SETUP quick_world)
    add_test(NAME reproduce_sim_main_quick
             COMMAND r4d-reproduce sim --root ${out}/world --table main --out ${out}/sim --quick)
    set_tests_properties(reproduce_sim_main_quick PROPERTIES FIXTURES_REQUIRED quick_world FIXTURES_SETUP quick_sim)
    # --resume after the finished run: every model from its training state, the same metrics.
    add_test(NAME reproduce_sim_resume_quick
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/resume_quick.sh $<TARGET_FILE:r4d-reproduce> ${out}/world ${out}/sim)
    set_tests_properties(reproduce_sim_resume_quick PROPERTIES FIXTURES_REQUIRED "quick_world;quick_sim")
    # The uncertainty table: two models with LaplaceHead, calibrated, on four conditions.
    add_test(NAME reproduce_sim_uncertainty_quick
             COMMAND r4d-reproduce sim --root ${out}/world --table uncertainty --out ${out}/uncertainty --quick)
    set_tests_properties(reproduce_sim_uncertainty_quick PROPERTIES FIXTURES_REQUIRED quick_world TIMEOUT 900)
    # The temporal table: drives of its own (8 of 10 s), single-frame and temporal models, the
    # track baselines, exact and noisy boxes, id switches.
    add_test(NAME reproduce_sim_temporal_quick
             COMMAND r4d-reproduce sim --table temporal --out ${out}/temporal --quick)
    set_tests_properties(reproduce_sim_temporal_quick PROPERTIES TIMEOUT 900)
    # Real KITTI labels live outside the repository (R4D_KITTI_DIR); without them the test skips.
    add_test(NAME reproduce_kitti_quick
             COMMAND ${CMAKE_COMMAND} -E env R4D_KITTI_DIR=${R4D_KITTI_DIR}
                     ${CMAKE_CURRENT_SOURCE_DIR}/kitti_quick.sh $<TARGET_FILE:r4d-reproduce> ${out}/kitti
                     ${PROJECT_SOURCE_DIR}/tools/kitti_splits)
    set_tests_properties(reproduce_kitti_quick PROPERTIES SKIP_RETURN_CODE 77)
    set_tests_properties(reproduce_demo_quick reproduce_sim_main_quick reproduce_kitti_quick PROPERTIES
        TIMEOUT 900 PROCESSORS 2)
endif()

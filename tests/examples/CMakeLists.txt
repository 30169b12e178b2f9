# The examples (examples/): each runs in this build (R4D_BUILD_EXAMPLES; custom_reference's test
# is in tests/references), and, labelled `install`, all of them build from an installed prefix
# alone and run, as a user's copy would (from_install.cmake). An example that finds what it shows
# wrong (a prediction that differs after reload) exits non-zero. The sanitizer build configures
# without examples, so neither is there.
set(r4d_examples train_save_reload detector_targets ablation_fusion ablation_pair_features ablation_relative_head)
foreach(example ${r4d_examples})
    if(TARGET ${example})
        add_test(NAME example_${example} COMMAND ${example} ${CMAKE_CURRENT_BINARY_DIR}/run/${example})
        set_tests_properties(example_${example} PROPERTIES LABELS example TIMEOUT 600)
    endif()
endforeach()
if(TARGET custom_reference AND TARGET train_save_reload)
    string(JOIN "," r4d_examples_list custom_reference ${r4d_examples})  # a list without ';' for the command line
    add_test(NAME examples_from_install
             COMMAND ${CMAKE_COMMAND}
                     -DBUILD_DIR=${PROJECT_BINARY_DIR}
                     -DEXAMPLES_DIR=${PROJECT_SOURCE_DIR}/examples
                     -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/from_install
                     -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
                     -DEXAMPLES=${r4d_examples_list}
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/from_install.cmake)
    # Installing, configuring and building six examples from scratch takes minutes on 2 cores.
    set_tests_properties(examples_from_install PROPERTIES LABELS install TIMEOUT 3600 RUN_SERIAL TRUE)
endif()

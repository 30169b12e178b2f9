r4d_add_test(r4d_test_parity parity.cpp small_rows.cpp)

# Where Debian's torch/torchvision are importable: the fixture script must reproduce the committed
# fixtures, and the mirror must reproduce r4d's predictions with weights r4d saved.
set(R4D_TORCH_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with torch 1.13 and torchvision 0.14 (Debian's)")
execute_process(COMMAND ${R4D_TORCH_PYTHON} -c "import torch, torchvision" RESULT_VARIABLE r4d_parity_torch_rc
                OUTPUT_QUIET ERROR_QUIET)
if(r4d_parity_torch_rc EQUAL 0)
    set(r4d_parity_fixtures ${PROJECT_SOURCE_DIR}/tests/fixtures/parity)
    set(r4d_parity_export ${CMAKE_CURRENT_BINARY_DIR}/r4d_export)
    add_test(NAME r4d_test_parity_fixtures_reproduce
             COMMAND ${R4D_TORCH_PYTHON} ${PROJECT_SOURCE_DIR}/tools/torch/make_parity_fixtures.py
                     --check ${r4d_parity_fixtures})
    set_tests_properties(r4d_test_parity_fixtures_reproduce PROPERTIES LABELS python)
    add_test(NAME r4d_test_parity_export COMMAND r4d_test_parity)
    set_tests_properties(r4d_test_parity_export PROPERTIES FIXTURES_SETUP r4d_parity_export
                         ENVIRONMENT R4D_PARITY_EXPORT=${r4d_parity_export})
    add_test(NAME r4d_test_parity_r4d_to_torch
             COMMAND ${R4D_TORCH_PYTHON} ${PROJECT_SOURCE_DIR}/tools/torch/make_parity_fixtures.py
                     --check-r4d ${r4d_parity_export} --fixtures ${r4d_parity_fixtures})
    set_tests_properties(r4d_test_parity_r4d_to_torch PROPERTIES FIXTURES_REQUIRED r4d_parity_export LABELS python)
    # A model trained by the mirror under torchrun (2 processes, gloo), loaded in C++: its
    # parity sample, written by the mirror's export, must come out in r4d.
    set(r4d_mirror_trained ${CMAKE_CURRENT_BINARY_DIR}/mirror_trained.safetensors)
    add_test(NAME r4d_test_parity_torchrun_train
             COMMAND ${R4D_TORCH_PYTHON} ${PROJECT_SOURCE_DIR}/tools/torch/torchrun.py --standalone --nproc_per_node=2
                     ${PROJECT_SOURCE_DIR}/tools/torch/r4d_mirror.py train --preset tiny-r4d-laplace --synthetic 8
                     --steps 3 --out ${r4d_mirror_trained})
    set_tests_properties(r4d_test_parity_torchrun_train PROPERTIES FIXTURES_SETUP r4d_mirror_trained TIMEOUT 300 LABELS python)
    add_test(NAME r4d_test_parity_torchrun_load COMMAND r4d_test_parity -tc=*trained by the mirror*)
    set_tests_properties(r4d_test_parity_torchrun_load PROPERTIES FIXTURES_REQUIRED r4d_mirror_trained
                         ENVIRONMENT R4D_MIRROR_TRAINED=${r4d_mirror_trained})
endif()

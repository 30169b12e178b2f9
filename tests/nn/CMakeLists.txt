r4d_add_test(r4d_test_nn
    gradcheck.cpp
    layers.cpp
    small_rows.cpp
    pair_rows.cpp
    torch_parity.cpp
    training.cpp)
target_include_directories(r4d_test_nn PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)

# Where Debian's torch is importable: check that the committed fixtures in tests/fixtures/nn still
# come out of tools/torch/make_nn_fixtures.py.
set(R4D_TORCH_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with torch 1.13 and torchvision 0.14 (Debian's)")
execute_process(COMMAND ${R4D_TORCH_PYTHON} -c "import torch" RESULT_VARIABLE r4d_nn_torch_rc OUTPUT_QUIET ERROR_QUIET)
if(r4d_nn_torch_rc EQUAL 0)
    add_test(NAME r4d_test_nn_fixtures_reproduce
             COMMAND ${R4D_TORCH_PYTHON} ${PROJECT_SOURCE_DIR}/tools/torch/make_nn_fixtures.py --check)
    set_tests_properties(r4d_test_nn_fixtures_reproduce PROPERTIES LABELS python)
endif()

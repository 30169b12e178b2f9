r4d_add_test(r4d_test_cnn conv.cpp onednn.cpp resnet.cpp roi_align.cpp safetensors.cpp npy.cpp weights.cpp)

# Where Debian's torch/torchvision are importable: regenerate the CNN fixtures (the committed small
# ones and the full ResNet-18 / ResNet-50-layer3 ones) into the build tree, then rerun the torch
# comparisons of r4d_test_cnn against them.
set(R4D_TORCH_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with torch 1.13 and torchvision 0.14 (Debian's)")
execute_process(COMMAND ${R4D_TORCH_PYTHON} -c "import torch, torchvision" RESULT_VARIABLE r4d_torch_rc
                OUTPUT_QUIET ERROR_QUIET)
if(r4d_torch_rc EQUAL 0)
    set(r4d_cnn_torch_dir ${CMAKE_CURRENT_BINARY_DIR}/torch_fixtures)
    add_test(NAME r4d_test_cnn_torch_fixtures
             COMMAND ${R4D_TORCH_PYTHON} ${PROJECT_SOURCE_DIR}/tools/torch/make_cnn_fixtures.py --full --out ${r4d_cnn_torch_dir})
    set_tests_properties(r4d_test_cnn_torch_fixtures PROPERTIES FIXTURES_SETUP r4d_cnn_torch LABELS python)
    add_test(NAME r4d_test_cnn_torch COMMAND r4d_test_cnn --test-case=*torch*)
    set_tests_properties(r4d_test_cnn_torch PROPERTIES FIXTURES_REQUIRED r4d_cnn_torch
                         ENVIRONMENT R4D_CNN_FIXTURE_DIR=${r4d_cnn_torch_dir})
endif()

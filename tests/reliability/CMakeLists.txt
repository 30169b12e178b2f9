r4d_add_test(r4d_test_reliability
    bad_inputs.cpp
    atomic_and_determinism.cpp)

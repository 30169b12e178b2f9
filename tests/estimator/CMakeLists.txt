r4d_add_test(r4d_test_estimator
    estimator.cpp
    image_estimator.cpp)

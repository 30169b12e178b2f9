r4d_add_test(r4d_test_baselines
    svr.cpp
    disnet.cpp
    kitti_protocol.cpp
    box_noise.cpp
    temporal.cpp)
target_link_libraries(r4d_test_baselines PRIVATE r4d::baselines)

#pragma once
// Hand-made scenes for the synthetic world's tests: a level camera 1.6 m above a straight, flat road.
#include <r4d/sim/frame.hpp>

namespace r4d::sim::test {

inline Scene flat_scene(int width = 320, int height = 96) {
    Scene sc;
    sc.lighting = Lighting::day;
    sc.width = width, sc.height = height;
    sc.camera = Camera::pinhole(190, 190, 160, 45);
    sc.pose = {1.6, 0.0};
    sc.road.offset = -sc.road.lane_center(sc.road.ego_lane);
    return sc;
}

inline Actor vehicle(const Scene& sc, const char* type, double s, double u, double h, double w, double l) {
    return {detail::place(sc, type, h, w, l, s, u, 0.0), ActorKind::vehicle, {0.8, 0.1, 0.1}, false};
}

}  // namespace r4d::sim::test

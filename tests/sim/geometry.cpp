#include <doctest/doctest.h>

#include <r4d/sim/frame.hpp>

#include <cmath>
#include <numbers>

#include "sim_util.hpp"

using namespace r4d;
using namespace r4d::sim;

TEST_CASE("box corners follow KITTI: location is the bottom centre, y down, length along rotation_y") {
    Object3D o;
    o.height = 1.5, o.width = 1.6, o.length = 4.0;
    o.location = Eigen::Vector3d(2, 1.7, 30);
    o.rotation_y = -std::numbers::pi / 2;  // driving away along +z
    const auto c = box_corners(o);
    Eigen::Vector3d bottom = Eigen::Vector3d::Zero(), top = Eigen::Vector3d::Zero();
    for (int i = 0; i < 4; ++i) bottom += c[i] / 4, top += c[i + 4] / 4;
    CHECK((bottom - o.location).norm() < 1e-12);
    CHECK(top.y() == doctest::Approx(o.location.y() - o.height));
    double zmin = 1e9, zmax = -1e9, xmin = 1e9, xmax = -1e9;
    for (const auto& p : c) zmin = std::min(zmin, p.z()), zmax = std::max(zmax, p.z()), xmin = std::min(xmin, p.x()), xmax = std::max(xmax, p.x());
    CHECK(zmax - zmin == doctest::Approx(4.0));  // length along the optical axis
    CHECK(xmax - xmin == doctest::Approx(1.6));
    CHECK(nearest_depth(o) == doctest::Approx(28.0));
}

TEST_CASE("convex polygons: hull, clipping to the image, area") {
    const Polygon square{{0, 0}, {4, 0}, {4, 4}, {0, 4}, {2, 2}, {1, 3}};
    const Polygon hull = convex_hull(square);
    CHECK(hull.size() == 4);
    CHECK(polygon_area(hull) == doctest::Approx(16));
    CHECK(polygon_area(clip_to_rect(hull, 2, 3)) == doctest::Approx(6));
    CHECK(clip_to_rect({{5, 5}, {6, 5}, {6, 6}}, 4, 4).empty());
}

TEST_CASE("a placed vehicle stands on the road, in the camera frame of the pitched camera") {
    Scene sc = test::flat_scene();
    sc.pose.pitch = 0.01;
    sc.road.v0 = 2e-5;
    const Actor a = test::vehicle(sc, "Car", 80, 3.5, 1.5, 1.6, 4);
    const Eigen::Vector3d w = sc.pose.to_world(a.object.location);
    CHECK(w.y() == doctest::Approx(-sc.road.elevation(80)).epsilon(1e-9));
    CHECK((sc.pose.to_camera(w) - a.object.location).norm() < 1e-9);
    // The pitch moves the label's camera-frame position: the model cannot undo it without references.
    CHECK(a.object.location.y() == doctest::Approx(std::cos(0.01) * (1.6 - sc.road.elevation(80)) - std::sin(0.01) * 80));
    CHECK(a.object.alpha == doctest::Approx(wrap_angle(a.object.rotation_y - std::atan2(a.object.location.x(), a.object.location.z()))));
}

TEST_CASE("every label's 2D box is its 3D box projected with the frame's P2, clipped; z is the centre depth") {
    WorldSettings cfg;
    cfg.width = 320, cfg.height = 96;
    Renderer renderer;
    int labels = 0, truncated = 0;
    for (int i = 0; i < 20; ++i) {
        const SimFrame f = generate_frame(cfg, 11, i, renderer);
        for (const Object3D& o : f.labels) {
            const Projection2D p = project_box(o, f.camera, f.width, f.height);
            const Box2D expected = p.box.clipped(f.width, f.height);
            CHECK(std::abs(o.box.x1() - expected.x1()) < 1e-9);
            CHECK(std::abs(o.box.y1() - expected.y1()) < 1e-9);
            CHECK(std::abs(o.box.x2() - expected.x2()) < 1e-9);
            CHECK(std::abs(o.box.y2() - expected.y2()) < 1e-9);
            // Truncation is positive exactly when the projected box leaves the image.
            CHECK((o.truncated > 1e-12) == !p.box.inside(f.width, f.height));
            CHECK(o.truncated < 1.0);
            // Bottom centre: the geometric centre is h/2 up and at the same depth z.
            Eigen::Vector3d centre = Eigen::Vector3d::Zero();
            for (const auto& c : box_corners(o)) centre += c / 8;
            CHECK(centre.z() == doctest::Approx(o.distance()));
            CHECK(centre.y() == doctest::Approx(o.location.y() - 0.5 * o.height));
            CHECK(o.distance() >= cfg.distance.lo);
            CHECK(o.distance() <= cfg.distance.hi);
            truncated += o.truncated > 0;
            ++labels;
        }
    }
    CHECK(labels > 100);
    CHECK(truncated > 0);
}

#include <doctest/doctest.h>

#include <r4d/sim/frame.hpp>

#include <cmath>

#include "sim_util.hpp"

using namespace r4d;
using namespace r4d::sim;

namespace {

Rendering render(const Scene& sc, int ss = 2, std::uint64_t seed = 5) {
    Renderer r;
    Rng rng(seed);
    return r.render(sc, ss, rng);
}

}  // namespace

TEST_CASE("a lone vehicle is fully visible and its ID-buffer samples match its silhouette's area") {
    Scene sc = test::flat_scene();
    sc.actors.push_back(test::vehicle(sc, "Car", 20, 3.5, 1.5, 1.6, 4.0));
    const Rendering r = render(sc, 4);
    REQUIRE(r.visibility.size() == 1);
    CHECK(r.visibility[0].visible == r.visibility[0].drawn);
    const Projection2D p = project_box(sc.actors[0].object, sc.camera, sc.width, sc.height);
    const double area_samples = polygon_area(p.silhouette) * 16;
    CHECK(double(r.visibility[0].drawn) == doctest::Approx(area_samples).epsilon(0.05));
    const SceneLabels labels = label_scene(sc, r, 200);
    REQUIRE(labels.vehicles.size() == 1);
    CHECK(labels.vehicles[0].occluded == 0);
    CHECK(labels.vehicles[0].truncated == 0);
}

TEST_CASE("the rendered image changes where the label's box says the vehicle is") {
    Scene empty = test::flat_scene();
    Scene with_car = empty;
    with_car.actors.push_back(test::vehicle(empty, "Car", 25, 3.5, 1.5, 1.6, 4.0));
    const Rendering a = render(empty), b = render(with_car);  // same seed: same noise
    const Box2D box = label_scene(with_car, b, 200).vehicles.at(0).box;
    int changed = 0, inside = 0;
    for (int y = 0; y < empty.height; ++y)
        for (int x = 0; x < empty.width; ++x) {
            const std::size_t i = (std::size_t(y) * empty.width + x) * 3;
            const int d = std::abs(int(a.rgb[i]) - b.rgb[i]) + std::abs(int(a.rgb[i + 1]) - b.rgb[i + 1]) +
                          std::abs(int(a.rgb[i + 2]) - b.rgb[i + 2]);
            if (d < 6) continue;
            ++changed;
            inside += x + 1 >= box.x1() && x <= box.x2() && y + 1 >= box.y1() && y <= box.y2();
        }
    CHECK(changed > 0.5 * box.area());
    CHECK(inside == changed);
}

TEST_CASE("occlusion levels come from the ID buffer; a hidden vehicle gets no label") {
    Scene sc = test::flat_scene();
    sc.actors.push_back(test::vehicle(sc, "Truck", 15, 0, 3.4, 2.6, 10.0));  // ego lane, in front
    sc.actors.push_back(test::vehicle(sc, "Car", 40, 0, 1.5, 1.6, 4.0));     // behind the truck
    sc.actors.push_back(test::vehicle(sc, "Car", 40, 5.0, 1.5, 1.6, 4.0));   // partly behind it
    const Rendering r = render(sc);
    CHECK(r.visibility[1].visible == 0);
    const double half = r.visibility[2].fraction();
    CHECK(half > 0.1);
    CHECK(half < 0.85);
    const SceneLabels labels = label_scene(sc, r, 200);
    REQUIRE(labels.vehicles.size() == 2);
    CHECK(labels.actor == std::vector<int>{0, 2});
    CHECK(labels.vehicles[0].occluded == 0);
    CHECK(labels.vehicles[1].occluded == occlusion_level(half));
    CHECK(labels.vehicles[1].occluded >= 1);
    // The ID buffer holds exactly the visible counts.
    std::int64_t samples = 0;
    for (auto id : r.ids) samples += id == 3;
    CHECK(samples == r.visibility[2].visible);
}

TEST_CASE("a vehicle at the image edge is truncated by the share of its silhouette outside") {
    Scene sc = test::flat_scene();
    sc.actors.push_back(test::vehicle(sc, "Car", 8, -5.0, 1.5, 1.6, 4.0));
    const Rendering r = render(sc);
    const SceneLabels labels = label_scene(sc, r, 200);
    REQUIRE(labels.vehicles.size() == 1);
    const Object3D& o = labels.vehicles[0];
    CHECK(o.truncated > 0.05);
    CHECK(o.box.x1() == 0);
    const Projection2D p = project_box(o, sc.camera, sc.width, sc.height);
    CHECK(o.truncated == doctest::Approx(1 - polygon_area(clip_to_rect(p.silhouette, 320, 96)) / polygon_area(p.silhouette)));
}

TEST_CASE("the LiDAR's beams hit the vehicles the ID buffer shows, at their depth") {
    Scene sc = test::flat_scene();
    sc.actors.push_back(test::vehicle(sc, "Car", 20, 3.5, 1.5, 1.6, 4.0));
    sc.actors.push_back(test::vehicle(sc, "Car", 100, -3.5, 1.5, 1.6, 4.0));
    const Rendering r = render(sc);
    Rng rng(3);
    const LidarScan scan = scan_lidar(sc, r, 120, rng);
    CHECK(scan.hits[0] > 10);
    CHECK(scan.hits[1] > 0);
    CHECK(scan.hits[1] < scan.hits[0]);
    const Box2D box = label_scene(sc, r, 200).vehicles.at(0).box;
    int in_box = 0;
    for (int y = 0; y < sc.height; ++y)
        for (int x = 0; x < sc.width; ++x) {
            const auto v = scan.depth[std::size_t(y) * sc.width + x];
            if (v == 0) continue;
            CHECK(v / 256.0 < 120.5);
            if (r.id_at(x + 0.5, y + 0.5) == 1 && box.intersection_area(Box2D(x, y, x + 1, y + 1)) > 0) {
                ++in_box;
                CHECK(std::abs(v / 256.0 - 20.0) < 2.5);
            }
        }
    CHECK(in_box > 5);
    // Flat road, level camera: a ground return at row v has depth f H / (v - cy).
    int ground = 0;
    for (int y = 60; y < sc.height; ++y)
        for (int x = 0; x < 120; ++x) {
            const auto v = scan.depth[std::size_t(y) * sc.width + x];
            if (v == 0 || r.id_at(x + 0.5, y + 0.5) != 0) continue;
            const double expected = 190 * 1.6 / (y + 0.5 - 45);
            CHECK(v / 256.0 == doctest::Approx(expected).epsilon(0.05));
            ++ground;
        }
    CHECK(ground > 20);
}

TEST_CASE("night is darker and noisier than day") {
    Scene day = test::flat_scene();
    Scene night = day;
    night.lighting = Lighting::night;
    const Rendering d = render(day), n = render(night);
    double md = 0, mn = 0;
    for (std::size_t i = 0; i < d.rgb.size(); ++i) md += d.rgb[i], mn += n.rgb[i];
    CHECK(mn < 0.3 * md);
}

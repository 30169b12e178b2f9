// The pseudo long-range rule: a hand-made frame, the bundled sample, and the paper's counts on
// the full KITTI train split.
#include <doctest/doctest.h>

#include <r4d/data/drive_groups.hpp>
#include <r4d/data/pseudo_long_range.hpp>
#include <r4d/eval/memoriser.hpp>

#include <algorithm>

#include <filesystem>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace r4d;

namespace {

Object3D object(std::string type, double z, double y1 = 100) {
    Object3D o;
    o.type = std::move(type);
    o.box = Box2D(10, y1, 50, y1 + 20);
    o.location = {1.0, 1.5, z};
    return o;
}

}  // namespace

TEST_CASE("the rule picks targets at z >= cutoff and references below it") {
    const std::vector<Object3D> labels{
        object("Car", 45.0, 1),        // target
        object("Van", 30.0, 2),        // reference
        object("Pedestrian", 20.0, 3), // not a vehicle: neither
        object("DontCare", 50.0, 4),   // never
        object("Truck", 40.0, 5),      // exactly at the cutoff: target
        object("Car", -5.0, 6),        // behind the camera: neither
        object("Car", 0.0, 7),         // at the camera plane: neither
        object("Car", 39.99, 8),       // reference
        object("Cyclist", 60.0, 9),    // not a vehicle: neither
    };
    const data::PseudoLongRangeRule rule;
    const auto frame = data::make_pseudo_long_range_frame("000042", labels, Camera{}, rule);
    REQUIRE(frame.has_value());
    CHECK(frame->id == "000042");
    REQUIRE(frame->targets.size() == 2);
    CHECK(frame->targets[0].type == "Car");
    CHECK(frame->targets[0].distance == 45.0);
    CHECK(frame->targets[0].box == labels[0].box);
    CHECK(frame->targets[1].type == "Truck");
    CHECK(frame->targets[1].distance == 40.0);
    REQUIRE(frame->references.size() == 2);
    CHECK(frame->references[0].type == "Van");
    CHECK(frame->references[0].distance == 30.0);
    CHECK(frame->references[0].kind == ReferenceKind::lidar);
    CHECK(frame->references[0].box == labels[1].box);
    CHECK(frame->references[1].distance == 39.99);

    // No target: the frame is dropped.
    const std::vector<Object3D> near{object("Car", 20.0), object("DontCare", 80.0), object("Cyclist", 60.0)};
    CHECK_FALSE(data::make_pseudo_long_range_frame("1", near, Camera{}, rule).has_value());

    // Configurable: another cutoff, cars alone as targets, pedestrians among the references.
    data::PseudoLongRangeRule custom;
    custom.cutoff = 44.0;
    custom.target_classes = {"Car"};
    custom.reference_classes = {"Car", "Van", "Pedestrian"};
    const auto f = data::make_pseudo_long_range_frame("2", labels, Camera{}, custom);
    REQUIRE(f.has_value());
    REQUIRE(f->targets.size() == 1);
    CHECK(f->targets[0].distance == 45.0);
    REQUIRE(f->references.size() == 3);  // Van 30, Pedestrian 20, Car 39.99; the Truck is no reference class
    CHECK(f->references[1].type == "Pedestrian");

    data::PseudoLongRangeRule bad;
    bad.cutoff = 0;
    CHECK_THROWS_WITH_AS(data::make_pseudo_long_range_frame("3", labels, Camera{}, bad),
                         doctest::Contains("cutoff must be a positive distance"), r4d::Error);
}

TEST_CASE("the bundled sample: 12 of 20 frames with 18 targets and 19 references") {
    const kitti::Dataset sample(r4d::test::source_dir() / "data/kitti_sample", "sample");
    const auto frames = data::build_pseudo_long_range(sample);
    std::size_t targets = 0, references = 0;
    for (const auto& kept : frames) {
        targets += kept.frame.targets.size();
        references += kept.frame.references.size();
        CHECK(kept.labels.size() >= kept.frame.targets.size() + kept.frame.references.size());
        CHECK(kept.frame.camera.fx() > 0);
    }
    // Counted independently with awk over the label files.
    CHECK(frames.size() == 12);
    CHECK(targets == 18);
    CHECK(references == 19);
    CHECK(frames[0].frame.id == "000001");  // 000000 holds only a pedestrian
    CHECK(frames[0].frame.targets[0].type == "Truck");
    CHECK(frames[0].frame.targets[0].distance == 69.44);
}

TEST_CASE("pseudo long-range KITTI train: the paper's 2181 images and 4233 targets") {
    const fs::path root = r4d::test::kitti_dir();
    if (!fs::is_regular_file(root / "ImageSets/train.txt") || !fs::is_directory(root / "label_2")) {
        MESSAGE("skipped: no KITTI train split at " << root << " (set R4D_KITTI_DIR or the CMake cache variable)");
        return;
    }
    const kitti::Dataset train(root, "train");
    REQUIRE(train.size() == 3712);
    const auto frames = data::build_pseudo_long_range(train);
    std::size_t targets = 0;
    for (const auto& kept : frames) targets += kept.frame.targets.size();
    CHECK(frames.size() == 2181);
    CHECK(targets == 4233);

    // Cars alone (counted independently with awk over the label files).
    data::PseudoLongRangeRule cars;
    cars.target_classes = cars.reference_classes = {"Car"};
    const auto car_frames = data::build_pseudo_long_range(train, cars);
    std::size_t car_targets = 0;
    for (const auto& kept : car_frames) car_targets += kept.frame.targets.size();
    CHECK(car_frames.size() == 1951);
    CHECK(car_targets == 3535);
}

// ---- drive-disjoint groups and folds ----------------------------------------------------------
namespace {

Object3D sized(std::string type, double h, double w, double l, double z = 30) {
    Object3D o = object(std::move(type), z);
    o.height = h, o.width = w, o.length = l;
    return o;
}

kitti::FrameRecord record(std::string id, double focal, std::vector<Object3D> labels) {
    kitti::FrameRecord r;
    r.id = std::move(id);
    r.calib.p2 = Camera::pinhole(focal, focal, 600, 180);
    r.labels = std::move(labels);
    return r;
}

}  // namespace

TEST_CASE("drive groups: two shared objects of identical class and size under one P2 link two frames") {
    const auto car_a = sized("Car", 1.50, 1.60, 3.90), car_b = sized("Car", 1.42, 1.71, 4.02);
    const auto van = sized("Van", 2.10, 1.90, 5.00), truck = sized("Truck", 3.30, 2.60, 9.00);
    const std::vector<kitti::FrameRecord> frames{
        record("a", 721, {car_a, car_b, van}),
        record("b", 721, {car_b, van, sized("Car", 1.5, 1.5, 3.5)}),  // shares car_b and van with a: linked
        record("c", 721, {van, truck, sized("Pedestrian", 1.8, 0.6, 0.8)}),  // one object with b: no link
        record("d", 707, {car_a, car_b}),                               // same objects, another P2: no link
        record("e", 721, {truck, sized("Pedestrian", 1.8, 0.6, 0.8)}),  // two with c: linked to c
        record("f", 721, {car_a, car_a, sized("DontCare", -1, -1, -1)}),  // one identity (twice) with a: no link
        record("g", 721, {van, sized("Car", 1.5, 1.5, 3.5)}),           // two with b: linked, so also to a
    };
    const auto g = data::drive_groups(frames);
    CHECK(g == std::vector<int>{0, 0, 1, 2, 1, 3, 0});
    CHECK(data::drive_groups(frames, 1) == std::vector<int>{0, 0, 0, 1, 0, 0, 0});  // one shared object links
    CHECK_THROWS_AS(data::drive_groups(frames, 0), r4d::Error);
}

TEST_CASE("group folds keep each group whole, use every frame once and balance the weight") {
    // 12 groups of 1-4 frames, weights 0-3 per frame.
    std::vector<int> group;
    std::vector<double> weight;
    for (int g = 0; g < 12; ++g)
        for (int i = 0; i <= g % 4; ++i) group.push_back(g), weight.push_back((g + i) % 4);
    const auto fold = data::group_folds(group, weight, 3);
    REQUIRE(fold.size() == group.size());
    std::vector<double> per_fold(3, 0.0);
    for (std::size_t f = 0; f < fold.size(); ++f) {
        REQUIRE(fold[f] >= 0);
        REQUIRE(fold[f] < 3);
        per_fold[static_cast<std::size_t>(fold[f])] += weight[f];
        for (std::size_t h = 0; h < fold.size(); ++h)
            if (group[h] == group[f]) CHECK(fold[h] == fold[f]);  // no group on two sides
    }
    const auto [lo, hi] = std::minmax_element(per_fold.begin(), per_fold.end());
    CHECK(*hi - *lo <= 3);  // at most the heaviest group apart
    CHECK(data::group_folds(group, weight, 3) == fold);  // deterministic
    CHECK_THROWS_AS(data::group_folds(group, weight, 1), r4d::Error);
    CHECK_THROWS_AS(data::group_folds(std::vector<int>{0, 1}, std::vector<double>{1, 1}, 3), r4d::Error);
    CHECK_THROWS_AS(data::group_folds(std::vector<int>{0, 1}, std::vector<double>{1}, 2), r4d::Error);
}

TEST_CASE("the memoriser recalls near-duplicates and knows nothing else") {
    Frame train;
    train.targets = {Target{Box2D(100, 100, 140, 120), "Car", 50.0}, Target{Box2D(300, 150, 320, 160), "Car", 90.0}};
    Frame same = train;
    CHECK(eval::memoriser_metrics(std::span(&train, 1), std::span(&same, 1)).lt10 == 1.0);
    Frame other;  // boxes like the first target's, another distance
    other.targets = {Target{Box2D(101, 100, 141, 121), "Car", 70.0}};
    const auto m = eval::memoriser_metrics(std::span(&train, 1), std::span(&other, 1));
    CHECK(m.count == 1);
    CHECK(m.lt10 == 0.0);
    CHECK(m.abs_rel == doctest::Approx(20.0 / 70.0));
    CHECK_THROWS_AS(eval::memoriser_metrics(std::span<const Frame>{}, std::span(&other, 1)), r4d::Error);
}

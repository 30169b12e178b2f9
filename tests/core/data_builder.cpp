// The pseudo long-range rule: a hand-made frame, the bundled sample, and the paper's counts on
// the full KITTI train split.
#include <doctest/doctest.h>

#include <r4d/data/pseudo_long_range.hpp>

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

// load_frames: the bundled KITTI sample, equality with the pseudo long-range builder on the full
// KITTI train split, and a tiny synthetic world generated here with its sidecars.
#include <doctest/doctest.h>

#include <r4d/data/frames.hpp>
#include <r4d/data/pseudo_long_range.hpp>
#include <r4d/sim/dataset.hpp>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "core/temp_dir.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace r4d;

namespace {

fs::path sample_root() { return test::source_dir() / "data" / "kitti_sample"; }

// load_frames with the defaults gives exactly the pseudo long-range builder's frames.
void check_same_as_pseudo_long_range(const fs::path& root, const std::string& split, double cutoff = 40) {
    const auto frames = data::load_frames(root, split, data::FrameOptions().cutoff(cutoff));
    data::PseudoLongRangeRule rule;
    rule.cutoff = cutoff;
    const auto expected = data::build_pseudo_long_range(kitti::Dataset(root, split), rule);
    REQUIRE(frames.size() == expected.size());
    std::size_t mismatches = 0, references = 0;
    for (std::size_t i = 0; i < frames.size(); ++i) {
        const Frame& a = frames[i];
        const Frame& b = expected[i].frame;
        bool same = a.id == b.id && a.camera.P() == b.camera.P() && a.targets.size() == b.targets.size() &&
                    a.references.size() == b.references.size() && a.width == 1242 && a.height == 375;
        for (std::size_t t = 0; same && t < a.targets.size(); ++t)
            same = a.targets[t].box == b.targets[t].box && a.targets[t].type == b.targets[t].type &&
                   a.targets[t].distance == b.targets[t].distance;
        for (std::size_t r = 0; same && r < a.references.size(); ++r) {
            const Reference &x = a.references[r], &y = b.references[r];
            same = x.box == y.box && x.distance == y.distance && x.kind == y.kind && x.confidence == y.confidence &&
                   x.type == y.type;
        }
        mismatches += same ? 0 : 1;
        references += a.references.size();
    }
    CHECK(mismatches == 0);
    MESSAGE(root.string() << " split " << split << ", cutoff " << cutoff << " m: " << frames.size() << " frames, "
                          << references << " references, identical to build_pseudo_long_range");
}

}  // namespace

TEST_CASE("load_frames on the bundled KITTI sample is the pseudo long-range split") {
    const auto frames = data::load_frames(sample_root(), "sample");
    std::size_t targets = 0, references = 0;
    for (const Frame& f : frames) targets += f.targets.size(), references += f.references.size();
    // Counted independently with awk over data/kitti_sample/label_2 (as r4d-kitti's test).
    CHECK(frames.size() == 12);
    CHECK(targets == 18);
    CHECK(references == 19);
    check_same_as_pseudo_long_range(sample_root(), "sample");
}

TEST_CASE("load_frames equals build_pseudo_long_range on the KITTI train split") {
    const fs::path root = test::kitti_dir();
    if (!fs::is_regular_file(root / "ImageSets" / "train.txt")) {
        MESSAGE("skipped: no KITTI labels at " << root.string());
        return;
    }
    check_same_as_pseudo_long_range(root, "train");
    check_same_as_pseudo_long_range(root, "train", 80);  // FrameOptions::cutoff moves LiDAR's range too
}

TEST_CASE("load_frames: LiDAR noise is seeded per frame, images give the frame size") {
    data::FrameOptions o;
    o.lidar->noise_relative = 0.05;
    const auto a = data::load_frames(sample_root(), "sample", o);
    const auto b = data::load_frames(sample_root(), "sample", o);
    const auto clean = data::load_frames(sample_root(), "sample");
    REQUIRE(a.size() == clean.size());
    bool all_same = true, any_moved = false;
    for (std::size_t i = 0; i < a.size(); ++i)
        for (std::size_t r = 0; r < a[i].references.size(); ++r) {
            all_same = all_same && a[i].references[r].distance == b[i].references[r].distance;
            any_moved = any_moved || a[i].references[r].distance != clean[i].references[r].distance;
            CHECK(a[i].references[r].box == clean[i].references[r].box);
        }
    CHECK(all_same);
    CHECK(any_moved);

    // A frame's references do not depend on which other frames are loaded.
    const std::string last = a.back().id;
    o.select = [&](const data::FrameInfo& info) { return info.id == last; };
    const auto one = data::load_frames(sample_root(), "sample", o);
    REQUIRE(one.size() == 1);
    REQUIRE(one[0].references.size() == a.back().references.size());
    for (std::size_t r = 0; r < one[0].references.size(); ++r)
        CHECK(one[0].references[r].distance == a.back().references[r].distance);

    // No LiDAR: no references. Radar on real KITTI: an error naming the missing sidecar.
    data::FrameOptions none;
    none.lidar.reset();
    for (const Frame& f : data::load_frames(sample_root(), "sample", none)) CHECK(f.references.empty());
    data::FrameOptions radar;
    radar.radar = RadarOptions{};
    CHECK_THROWS_WITH_AS(data::load_frames(sample_root(), "sample", radar), doctest::Contains("radar/"), Error);
    data::FrameOptions images;
    images.load_images = true;
    CHECK_THROWS_WITH_AS(data::load_frames(sample_root(), "sample", images), doctest::Contains("image"), Error);

    // A user's source adds to the options' sources (issue 30: it used to replace LiDAR without a
    // word); with LiDAR switched off it is the only one.
    struct OneMore {
        std::vector<Reference> references(const SceneRecord&, Rng&) const {
            Reference r;
            r.box = Box2D(10, 10, 20, 20);
            r.distance = 5;
            r.kind = ReferenceKind::map;
            r.type = "Pole";
            return {r};
        }
    };
    const auto with_source = data::load_frames(sample_root(), "sample", OneMore{});
    const auto lidar_only = data::load_frames(sample_root(), "sample");
    REQUIRE(with_source.size() == lidar_only.size());
    for (std::size_t i = 0; i < with_source.size(); ++i) {
        REQUIRE(with_source[i].references.size() == lidar_only[i].references.size() + 1);
        for (std::size_t r = 0; r < lidar_only[i].references.size(); ++r)
            CHECK(with_source[i].references[r].distance == lidar_only[i].references[r].distance);
        CHECK(with_source[i].references.back().type == "Pole");
    }
    for (const Frame& f : data::load_frames(sample_root(), "sample", OneMore{}, none)) CHECK(f.references.size() == 1);

    // KITTI's images differ in size: frame 000000 is 1224 x 370.
    const fs::path kitti = test::kitti_dir();
    if (fs::is_regular_file(kitti / "image_2" / "000000.png") && fs::is_regular_file(kitti / "ImageSets/train.txt")) {
        images.select = [&](const data::FrameInfo& f) {
            return fs::is_regular_file(kitti / "image_2" / (f.id + ".png"));
        };
        images.keep_frames_without_targets = true;
        const auto with_images = data::load_frames(kitti, "train", images);
        REQUIRE(!with_images.empty());
        CHECK(with_images[0].id == "000000");
        CHECK(with_images[0].width == 1224);
        CHECK(with_images[0].height == 370);
        CHECK(with_images[0].image->shape()[2] == 3);
    }
}

TEST_CASE("load_frames on a synthetic world: sidecars, depth, world size and lighting") {
    test::TempDir dir;
    sim::WorldSettings cfg;
    cfg.width = 320, cfg.height = 96;
    cfg.lighting = sim::Lighting::night;
    sim::write_dataset(dir.path(), cfg, 11, 6, 0.34);

    data::FrameOptions o;
    o.radar = RadarOptions{};
    o.map = MapOptions{};
    o.load_depth = true;
    o.keep_frames_without_targets = true;
    const auto frames = data::load_frames(dir.path(), "trainval", o);
    REQUIRE(frames.size() == 6);
    std::size_t lidar = 0, radar = 0, map = 0, far_radar = 0;
    for (const Frame& f : frames) {
        CHECK(f.width == 320);  // from world.json: no images loaded
        CHECK(f.height == 96);
        const auto side = sim::read_sidecars(dir.path(), f.id);
        // LiDAR references are the sidecar's detections at z < 40 m (its range noise can push a
        // detection just past it), with their scores; radar and map follow, in order.
        std::vector<const Reference*> by_kind[3];
        ReferenceKind last = ReferenceKind::lidar;
        for (const Reference& r : f.references) {
            CHECK(int(r.kind) >= int(last));
            last = r.kind;
            by_kind[int(r.kind)].push_back(&r);
        }
        std::vector<Object3D> detected;
        for (const Object3D& d : side.lidar)
            if (d.location.z() < 40) detected.push_back(d);
        REQUIRE(by_kind[0].size() == detected.size());
        for (std::size_t i = 0; i < detected.size(); ++i) {
            CHECK(by_kind[0][i]->distance == detected[i].location.z());
            CHECK(by_kind[0][i]->confidence == *detected[i].score);
        }
        // Radar: distance = range cos(azimuth); map: the sidecar's projected boxes, recomputed.
        CHECK(by_kind[1].size() <= side.radar.size());
        for (const Reference* r : by_kind[1]) far_radar += r->distance > 40 ? 1 : 0;
        REQUIRE(by_kind[2].size() == side.map.size());
        for (std::size_t i = 0; i < side.map.size(); ++i) {
            const Box2D &a = by_kind[2][i]->box, &b = side.map[i].box;
            CHECK(a.x1() == doctest::Approx(b.x1()).epsilon(1e-9));
            CHECK(a.y2() == doctest::Approx(b.y2()).epsilon(1e-9));
            CHECK(by_kind[2][i]->distance == side.map[i].location.z());
        }
        lidar += by_kind[0].size(), radar += by_kind[1].size(), map += by_kind[2].size();
        // Depth in metres, the sidecar's value / 256.
        REQUIRE(f.depth.has_value());
        CHECK(f.depth->shape()[0] == 96);
        CHECK(f.depth->shape()[2] == 1);
        std::size_t nonzero = 0, wrong = 0;
        for (std::size_t p = 0; p < side.depth.values.size(); ++p) {
            wrong += f.depth->data()[p] == float(side.depth.values[p] / 256.0) ? 0 : 1;
            nonzero += side.depth.values[p] ? 1 : 0;
        }
        CHECK(wrong == 0);
        CHECK(nonzero > 0);
    }
    CHECK(lidar > 0);
    CHECK(radar > 0);
    CHECK(map > 0);
    CHECK(far_radar > 0);
    MESSAGE("synthetic world, 6 frames: " << lidar << " lidar, " << radar << " radar (" << far_radar
                                          << " beyond 40 m), " << map << " map references");

    // Images give the frame its size; radar can take the association box the sidecar records.
    o.load_images = true;
    o.radar->use_associated_box = true;
    const auto with_images = data::load_frames(dir.path(), "trainval", o);
    CHECK(with_images[0].image->shape()[1] == 320);
    for (const Frame& f : with_images) {
        const auto side = sim::read_radar(dir.path() / "radar" / (f.id + ".txt"));
        std::set<std::pair<double, double>> boxes;
        for (const auto& r : side) boxes.insert({r.box.x1(), r.box.y2()});
        for (const Reference& r : f.references)
            if (r.kind == ReferenceKind::radar) CHECK(boxes.count({r.box.x1(), r.box.y2()}) == 1);
    }

    // The world has one lighting: selecting by it keeps all frames or none.
    data::FrameOptions night;
    night.keep_frames_without_targets = true;
    night.select = data::lighting_is(sim::Lighting::night);
    CHECK(data::load_frames(dir.path(), "trainval", night).size() == 6);
    night.select = data::lighting_is(sim::Lighting::day);
    CHECK(data::load_frames(dir.path(), "trainval", night).empty());
    // Real KITTI records no lighting: asking for it is an error, not an empty set.
    CHECK_THROWS_WITH_AS(data::load_frames(sample_root(), "sample", night), doctest::Contains("lighting"), Error);
}

#include <doctest/doctest.h>

#include <r4d/baselines/kitti_geometry.hpp>

#include <cmath>
#include <filesystem>

#include "../test_util.hpp"

using namespace r4d;

namespace {
std::string split_file(const char* name) { return (test::source_dir() / "tools" / "kitti_splits" / name).string(); }
}  // namespace

TEST_CASE("the committed KITTI splits partition the train split") {
    const auto train80 = kitti::read_image_set(split_file("train80.txt"));
    const auto eval20 = kitti::read_image_set(split_file("eval20.txt"));
    const auto fit = kitti::read_image_set(split_file("tune_fit.txt"));
    const auto val = kitti::read_image_set(split_file("tune_val.txt"));
    CHECK(train80.size() == 2970);
    CHECK(eval20.size() == 742);
    CHECK(fit.size() + val.size() == train80.size());
    std::vector<std::string> all(train80);
    all.insert(all.end(), eval20.begin(), eval20.end());
    std::sort(all.begin(), all.end());
    CHECK(std::adjacent_find(all.begin(), all.end()) == all.end());
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_regular_file(root / "ImageSets" / "train.txt")) {
        MESSAGE("no KITTI labels at " << root << ": skipping the comparison with ImageSets/train.txt");
        return;
    }
    auto train = kitti::read_image_set(root / "ImageSets" / "train.txt");
    std::sort(train.begin(), train.end());
    CHECK(all == train);
}

TEST_CASE("the geometry-only KITTI comparison, quick size") {
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_directory(root / "label_2")) {
        MESSAGE("no KITTI labels at " << root << ": skipping the quick KITTI comparison");
        return;
    }
    baselines::KittiGeometryOptions o;
    o.root = root;
    o.train_split = split_file("train80.txt");
    o.eval_split = split_file("eval20.txt");
    o.quick = true;
    o.progress = train::TrainerOptions::Progress::never;
    const auto report = baselines::compare_kitti_geometry(o);
    CHECK(report.train_frames == 300);
    CHECK(report.eval_frames == 120);
    REQUIRE(report.methods.size() == 4);
    const char* names[] = {"SVR", "DisNet", "R4D-NA", "R4D"};
    for (std::size_t i = 0; i < 4; ++i) {
        const auto& m = report.methods[i];
        CAPTURE(m.name);
        MESSAGE(m.name << ": <10% " << m.metrics.lt10 << ", abs_rel " << m.metrics.abs_rel);
        CHECK(m.name == names[i]);
        CHECK(m.targets == report.eval_targets);
        CHECK(m.metrics.lt5 <= m.metrics.lt10);
        CHECK(m.metrics.lt10 <= m.metrics.lt15);
        CHECK(m.metrics.lt10 > 0.2);  // far better than chance, even trained briefly
        CHECK(m.metrics.abs_rel < 0.3);
        CHECK(std::isfinite(m.metrics.rmse));
        CHECK(m.train_seconds > 0);
        CHECK(m.seconds_per_target > 0);
        const nlohmann::json j = m;
        CHECK(j.at("lt10").get<double>() == m.metrics.lt10);
        CHECK(j.at("targets").get<std::size_t>() == m.targets);
    }
}

TEST_CASE("pseudo long-range frames carry KITTI's size and pass validation") {
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_directory(root / "label_2")) {
        MESSAGE("no KITTI labels at " << root << ": skipping");
        return;
    }
    const auto frames = baselines::load_pseudo_long_range_frames(root, "train");
    std::size_t targets = 0;
    for (const auto& f : frames) {
        targets += f.targets.size();
        CHECK_FALSE(f.image.has_value());
        if (f.id == "000000") {  // its image exists and is 1224 x 370
            CHECK(f.width == 1224);
            CHECK(f.height == 370);
        } else if (f.width != 1242 || f.height != 375) {
            FAIL_CHECK("frame " << f.id << " is " << f.width << " x " << f.height);
        }
    }
    CHECK(frames.size() == 2181);  // the paper's pseudo long-range train split
    CHECK(targets == 4233);
}

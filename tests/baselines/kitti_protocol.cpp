#include <doctest/doctest.h>

#include <r4d/experiments/kitti_protocol.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "../core/temp_dir.hpp"
#include "../test_util.hpp"

using namespace r4d;

TEST_CASE("the committed KITTI folds partition the train split, drive-disjoint, as r4d-kitti splits makes them") {
    std::vector<std::string> all;
    for (const auto& f : test::kitti_folds()) {
        const auto ids = kitti::read_image_set(f);
        CHECK(ids.size() > 400);
        all.insert(all.end(), ids.begin(), ids.end());
    }
    std::sort(all.begin(), all.end());
    CHECK(std::adjacent_find(all.begin(), all.end()) == all.end());  // no id on two sides
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_regular_file(root / "ImageSets" / "train.txt")) {
        MESSAGE("no KITTI labels at " << root << ": skipping the comparison with ImageSets/train.txt");
        return;
    }
    auto train = kitti::read_image_set(root / "ImageSets" / "train.txt");
    std::sort(train.begin(), train.end());
    CHECK(all == train);  // every id used once
    // Rebuilt from the labels: the same groups and folds as committed.
    const auto d = data::drive_folds(kitti::Dataset(root, "train"), {}, 5);
    CHECK(*std::max_element(d.group.begin(), d.group.end()) + 1 == 781);
    for (int k = 0; k < 5; ++k) {
        std::vector<std::string> expected;
        for (std::size_t i = 0; i < d.records.size(); ++i)
            if (d.fold[i] == k) expected.push_back(d.records[i].id);
        CHECK(kitti::read_image_set(test::kitti_folds()[k]) == expected);
    }
}

TEST_CASE("the geometry-only KITTI comparison, quick size: one fold, hyper-parameters chosen inside train") {
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_directory(root / "label_2")) {
        MESSAGE("no KITTI labels at " << root << ": skipping the quick KITTI comparison");
        return;
    }
    experiments::KittiGeometryOptions o;
    o.root = root;
    o.folds = test::kitti_folds();
    o.quick = true;
    o.progress = train::TrainerOptions::Progress::never;
    const auto report = experiments::compare_kitti_geometry(o);
    REQUIRE(report.folds.size() == 1);
    const auto& fold = report.folds[0];
    CHECK(fold.train_frames == 300);
    CHECK(fold.eval_frames == 120);
    // Drive-disjoint: the memoriser stays far below its every-5th-id level (~84 %).
    CHECK(fold.memoriser_lt10 < 0.7);
    REQUIRE(fold.methods.size() == 5);
    REQUIRE(report.summary.size() == 5);
    const char* names[] = {"SVR", "DisNet", "R4D-NA", "R4D", "R4D-Laplace"};
    for (std::size_t i = 0; i < 5; ++i) {
        const auto& r = fold.methods[i];
        const auto& m = r.evaluation.metrics;
        CAPTURE(r.name);
        MESSAGE(r.name << ": <10% " << m.lt10 << ", abs_rel " << m.abs_rel << " (" << r.setting << ")");
        CHECK(r.name == names[i]);
        CHECK(m.count == fold.eval_targets);
        CHECK(m.lt5 <= m.lt10);
        CHECK(m.lt10 <= m.lt15);
        CHECK(m.lt10 > 0.2);  // far better than chance, even trained briefly
        CHECK(m.abs_rel < 0.3);
        CHECK(std::isfinite(m.rmse));
        CHECK(r.train_seconds > 0);
        CHECK(r.evaluation.seconds_per_target > 0);
        // A choice was made among the candidates, and the chosen one is the best of them inside train.
        REQUIRE(r.selection.size() >= 2);
        const auto best = std::min_element(r.selection.begin(), r.selection.end(),
                                           [](const auto& a, const auto& b) { return a.second < b.second; });
        CHECK(best->first == r.setting);
        // results.json's row: the metrics schema (eval/table.hpp) with the chosen setting.
        const nlohmann::json j = r;
        CHECK(j.at("lt10").get<double>() == m.lt10);
        CHECK(j.at("count").get<std::size_t>() == m.count);
        CHECK(j.at("seconds_per_target").get<double>() == r.evaluation.seconds_per_target);
        CHECK(j.at("train_seconds").get<double>() == r.train_seconds);
        CHECK(j.at("setting") == r.setting);
        CHECK(j.get<eval::MethodRow>().evaluation.metrics.abs_rel == m.abs_rel);
        // One fold: the summary is that fold, with no spread.
        CHECK(report.summary[i].mean.abs_rel == m.abs_rel);
        CHECK(report.summary[i].sd.abs_rel == 0);
        // Only the uncertainty head gives intervals: calibrated by what its inner run fitted.
        const auto& e = r.evaluation;
        CHECK(e.intervals.has_value() == (r.name == "R4D-Laplace"));
        if (e.intervals) {
            CHECK(r.calibration != SpreadCalibration{});  // fitted, not the identity
            CHECK(r.calibration.below.factor > 0);
            CHECK(r.calibration.above.factor > 0);
            CHECK(r.raw_spreads.size() == e.spreads.size());
            CHECK(r.raw_spreads != e.spreads);
            CHECK(r.baseline.half90 > r.baseline.half80);
            CHECK(r.baseline.half80 > 0);
            CHECK(e.intervals_by_distance.size() == e.by_distance.size());
            CHECK(e.intervals->coverage90 > 0.5);
            CHECK(e.intervals->coverage80 <= e.intervals->coverage90);
            REQUIRE(r.without_references);
            CHECK(r.without_references->predictions.size() == e.predictions.size());
            CHECK(e.spreads.size() == e.predictions.size());
        }
    }
}

TEST_CASE("fold summaries: mean and sample standard deviation of every metric") {
    eval::Metrics a, b;
    a.lt10 = 0.8, a.abs_rel = 0.06, a.count = 10;
    b.lt10 = 0.9, b.abs_rel = 0.04, b.count = 12;
    const std::vector<eval::Metrics> folds{a, b};
    const auto s = eval::summarise("x", folds);
    CHECK(s.folds == 2);
    CHECK(s.mean.count == 22);
    CHECK(s.mean.lt10 == doctest::Approx(0.85));
    CHECK(s.mean.abs_rel == doctest::Approx(0.05));
    CHECK(s.sd.count == 22);  // the same targets, no placeholder
    CHECK(s.sd.lt10 == doctest::Approx(std::sqrt(0.005)));
    CHECK(s.sd.abs_rel == doctest::Approx(std::sqrt(0.0002)));
    const nlohmann::json j = s;
    CHECK(j.at("folds") == 2);
    CHECK(j.at("mean").at("count") == 22);
    CHECK(j.get<eval::MetricsSummary>().sd.abs_rel == s.sd.abs_rel);
}

TEST_CASE("pseudo long-range frames carry KITTI's size and pass validation") {
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_directory(root / "label_2")) {
        MESSAGE("no KITTI labels at " << root << ": skipping");
        return;
    }
    const auto frames = experiments::load_pseudo_long_range_frames(root, "train");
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

TEST_CASE("a single train -> val run (the paper's protocol) validates on a drive-disjoint fifth of train") {
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_directory(root / "label_2")) {
        MESSAGE("no KITTI labels at " << root << ": skipping");
        return;
    }
    // A root with KITTI's layout whose train is folds 1-4 and whose val is fold 0.
    const test::TempDir dir;
    std::filesystem::create_directory_symlink(std::filesystem::absolute(root / "label_2"), dir / "label_2");
    std::filesystem::create_directory_symlink(std::filesystem::absolute(root / "calib"), dir / "calib");
    std::filesystem::create_directories(dir / "ImageSets");
    const auto folds = test::kitti_folds();
    std::string train_text;
    for (std::size_t k = 1; k < folds.size(); ++k)
        for (const auto& id : kitti::read_image_set(folds[k])) train_text += id + "\n";
    io::write_text_atomically(dir / "ImageSets" / "train.txt", train_text);
    std::filesystem::copy_file(folds[0], dir / "ImageSets" / "val.txt");

    // Five drive-disjoint folds of the train split: the first validates, all five calibrate.
    const auto drive_folds = experiments::detail::drive_fold_ids(dir.path(), "train", {});
    REQUIRE(drive_folds.size() == 5);
    const auto& inner = drive_folds.front();
    const auto train_ids = kitti::read_image_set(dir / "ImageSets" / "train.txt");
    CHECK(inner.size() > train_ids.size() / 8);
    CHECK(inner.size() < train_ids.size() / 3);
    std::size_t dealt = 0;
    for (const auto& ids : drive_folds) {
        dealt += ids.size();
        for (const auto& id : ids) CHECK(std::find(train_ids.begin(), train_ids.end(), id) != train_ids.end());
    }
    CHECK(dealt == train_ids.size());  // every frame in one fold

    experiments::KittiGeometryOptions o;
    o.root = dir.path();
    o.train_split = "train";
    o.eval_split = "val";
    o.methods = {"SVR", "DisNet"};
    o.quick = true;
    const auto report = experiments::compare_kitti_geometry(o);
    REQUIRE(report.folds.size() == 1);
    CHECK(report.folds[0].eval_split == "val");
    CHECK(report.folds[0].methods[0].selection.size() == 9);
    CHECK(report.folds[0].methods[1].selection.size() == 4);
    CHECK(report.folds[0].methods[1].evaluation.metrics.lt10 > 0.5);
}

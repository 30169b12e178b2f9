#include <doctest/doctest.h>

#include <r4d/baselines/box_overlap.hpp>
#include <r4d/experiments/kitti_protocol.hpp>
#include <r4d/baselines/svr.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/graph/graph.hpp>

#include <cmath>
#include <filesystem>
#include <limits>

#include "../test_util.hpp"
#include "synthetic.hpp"

using namespace r4d;

namespace {
// Pinhole frames plus boxes that touch the image's edges and one of a single pixel.
std::vector<Frame> frames_with_edge_boxes() {
    auto frames = test::pinhole_frames(40, 11);
    for (auto& f : frames) {
        f.references.push_back(Reference{Box2D(0, 0, 30, 20), 12.0, ReferenceKind::lidar, 1.0, "Car"});
        f.references.push_back(Reference{Box2D(1200, 300, 1242, 375), 9.0, ReferenceKind::lidar, 1.0, "Van"});
        f.targets.push_back(Target{Box2D(600, 180, 601, 181), "Car", 80.0});
    }
    return frames;
}
bool same_boxes(const std::vector<Frame>& a, const std::vector<Frame>& b) {
    for (std::size_t i = 0; i < a.size(); ++i) {
        for (std::size_t t = 0; t < a[i].targets.size(); ++t)
            if (!(a[i].targets[t].box == b[i].targets[t].box)) return false;
        for (std::size_t r = 0; r < a[i].references.size(); ++r)
            if (!(a[i].references[r].box == b[i].references[r].box)) return false;
    }
    return true;
}
}  // namespace

TEST_CASE("box noise: zero is the identity, a seed gives one result") {
    const auto clean = frames_with_edge_boxes();
    auto zero = clean;
    apply_box_noise(zero, 0.0, 7);
    CHECK(same_boxes(zero, clean));
    auto a = clean, b = clean, c = clean;
    apply_box_noise(a, 0.1, 7);
    apply_box_noise(b, 0.1, 7);
    apply_box_noise(c, 0.1, 8);
    CHECK(same_boxes(a, b));
    CHECK_FALSE(same_boxes(a, clean));
    CHECK_FALSE(same_boxes(a, c));
    // Distances, classes and counts are untouched.
    for (std::size_t i = 0; i < a.size(); ++i) {
        REQUIRE(a[i].targets.size() == clean[i].targets.size());
        for (std::size_t t = 0; t < a[i].targets.size(); ++t) {
            CHECK(a[i].targets[t].distance == clean[i].targets[t].distance);
            CHECK(a[i].targets[t].type == clean[i].targets[t].type);
        }
    }
}

TEST_CASE("box noise keeps boxes valid: inside the image, at least a pixel a side") {
    for (double fraction : {0.02, 0.1, 0.5}) {
        CAPTURE(fraction);
        auto frames = frames_with_edge_boxes();
        apply_box_noise(frames, fraction, 3);
        for (const Frame& f : frames) {
            CHECK_NOTHROW(graph::validate(f));
            const auto check = [&](const Box2D& b) {
                CHECK(b.x1() >= 0);
                CHECK(b.y1() >= 0);
                CHECK(b.x2() <= f.width);
                CHECK(b.y2() <= f.height);
                CHECK(b.width() >= box_noise_min_side - 1e-9);
                CHECK(b.height() >= box_noise_min_side - 1e-9);
            };
            for (const Target& t : f.targets) check(t.box);
            for (const Reference& r : f.references) check(r.box);
        }
    }
}

TEST_CASE("box noise: edge offsets have the asked spread, relative to the box's side") {
    Rng rng(5);
    const Box2D box(500, 150, 600, 200);  // 100 x 50, far from the edges: no clipping at 5 %
    double sx = 0, sy = 0, mx = 0;
    const int n = 4000;
    for (int i = 0; i < n; ++i) {
        const Box2D j = jitter_box(box, 0.05, 1242, 375, rng);
        const double dx = (j.x1() - box.x1()) / box.width(), dy = (j.y2() - box.y2()) / box.height();
        mx += dx, sx += dx * dx, sy += dy * dy;
    }
    CHECK(std::abs(mx / n) < 0.005);
    CHECK(std::sqrt(sx / n) == doctest::Approx(0.05).epsilon(0.08));
    CHECK(std::sqrt(sy / n) == doctest::Approx(0.05).epsilon(0.08));
}

TEST_CASE("IoU of hand-made boxes") {
    const Box2D a(0, 0, 10, 10);
    CHECK(r4d::iou(a, a) == 1.0);
    CHECK(r4d::iou(a, Box2D(5, 0, 15, 10)) == doctest::Approx(50.0 / 150.0));  // half shifted
    CHECK(r4d::iou(a, Box2D(2, 2, 7, 6)) == doctest::Approx(20.0 / 100.0));    // inside
    CHECK(r4d::iou(Box2D(2, 2, 7, 6), a) == doctest::Approx(20.0 / 100.0));    // symmetric
    CHECK(r4d::iou(a, Box2D(5, 5, 20, 15)) == doctest::Approx(25.0 / 225.0));  // corner overlap
    CHECK(r4d::iou(a, Box2D(10, 0, 20, 10)) == 0.0);                          // touching
    CHECK(r4d::iou(a, Box2D(30, 30, 40, 40)) == 0.0);                         // disjoint
    const Box2D line(3, 3, 3, 8);                                                   // zero width
    CHECK(r4d::iou(line, line) == 1.0);
    CHECK(r4d::iou(line, a) == 0.0);
    CHECK(r4d::iou(line, Box2D(4, 4, 4, 9)) == 0.0);
}

namespace {
// Boxes of car-like shapes well inside the image, so the noise is not clipped.
std::vector<Frame> central_box_frames(int count) {
    Rng rng(21);
    std::vector<Frame> frames(static_cast<std::size_t>(count));
    for (Frame& f : frames) {
        f.width = 1242, f.height = 375;
        for (int t = 0; t < 4; ++t) {
            const double h = rng.uniform(15.0, 60.0), w = h * rng.uniform(1.0, 2.0);
            const double x = rng.uniform(300.0, 800.0), y = rng.uniform(100.0, 200.0);
            f.targets.push_back(Target{Box2D(x, y, x + w, y + h), "Car", 50.0});
        }
    }
    return frames;
}
}  // namespace

TEST_CASE("box noise overlap: 1 at fraction 0, about 0.74 at 0.1") {
    const auto labels = central_box_frames(500);  // 2000 boxes: the mean's error is about 0.002
    auto same = labels;
    apply_box_noise(same, 0.0, 4);
    const auto zero = baselines::target_box_overlap(labels, same);
    CHECK(zero.targets == 2000);
    CHECK(zero.mean_iou == 1.0);
    CHECK(zero.share_at_threshold == 1.0);
    CHECK(zero.threshold == baselines::kitti_true_positive_iou);

    std::vector<double> means;
    for (double fraction : {0.05, 0.1, 0.15}) {
        auto noisy = labels;
        apply_box_noise(noisy, fraction, 4);
        const auto o = baselines::target_box_overlap(labels, noisy);
        MESSAGE("fraction " << fraction << ": mean IoU " << o.mean_iou << ", share >= 0.7 " << o.share_at_threshold);
        means.push_back(o.mean_iou);
        if (fraction == 0.1) {
            CHECK(o.mean_iou > 0.72);
            CHECK(o.mean_iou < 0.76);
            CHECK(o.share_at_threshold > 0.62);  // a Monte Carlo without clipping gives 0.68
            CHECK(o.share_at_threshold < 0.74);
        }
    }
    CHECK(means[0] > means[1]);
    CHECK(means[1] > means[2]);
    // Only targets count: jittering the references alone moves nothing.
    auto refs_only = labels;
    for (Frame& f : refs_only) f.references.push_back(Reference{Box2D(10, 10, 50, 40), 20.0});
    auto jittered = refs_only;
    apply_box_noise(jittered, 0.1, 4);
    for (std::size_t i = 0; i < jittered.size(); ++i) jittered[i].targets = refs_only[i].targets;
    CHECK(baselines::target_box_overlap(refs_only, jittered).mean_iou == 1.0);
}

TEST_CASE("box noise overlap: mismatched frames are errors") {
    const auto labels = central_box_frames(3);
    auto fewer = labels;
    fewer.pop_back();
    CHECK_THROWS_WITH_AS(baselines::target_box_overlap(labels, fewer), doctest::Contains("noisy ones"), r4d::Error);
    fewer = labels;
    fewer[1].targets.pop_back();
    CHECK_THROWS_WITH_AS(baselines::target_box_overlap(labels, fewer), doctest::Contains("frame 1"), r4d::Error);
    CHECK_THROWS_WITH_AS(baselines::target_box_overlap(labels, labels, 1.5), doctest::Contains("threshold"),
                         r4d::Error);
}

TEST_CASE("box noise: bad values are errors") {
    auto frames = frames_with_edge_boxes();
    Rng rng(1);
    for (double bad : {-0.01, 0.51, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
        CAPTURE(bad);
        CHECK_THROWS_WITH_AS(apply_box_noise(frames, bad, 1), doctest::Contains("fraction"), r4d::Error);
        CHECK_THROWS_AS(jitter_box(Box2D(0, 0, 5, 5), bad, 100, 100, rng), r4d::Error);
    }
    CHECK_THROWS_WITH_AS(jitter_box(Box2D(0, 0, 5, 5), 0.1, 0, 100, rng), doctest::Contains("image size"),
                         r4d::Error);
}

TEST_CASE("KITTI comparison options: bad values are errors") {
    experiments::KittiGeometryOptions o;
    o.root = "unused";
    CHECK_THROWS_WITH_AS(experiments::validate(o), doctest::Contains("give at least two folds, or a train and an eval split"),
                         r4d::Error);  // the folds are a required input: no default path
    o.folds = {"fold_a.txt", "fold_b.txt"};
    CHECK_NOTHROW(experiments::validate(o));
    SUBCASE("box noise") {
        o.box_noise = -0.1;
        CHECK_THROWS_WITH_AS(experiments::validate(o), doctest::Contains("box_noise"), r4d::Error);
        o.box_noise = std::numeric_limits<double>::quiet_NaN();
        CHECK_THROWS_WITH_AS(experiments::validate(o), doctest::Contains("box_noise"), r4d::Error);
    }
    SUBCASE("methods") {
        o.methods = {"SVR", "Zhu"};
        CHECK_THROWS_WITH_AS(experiments::validate(o), doctest::Contains("unknown method 'Zhu'"), r4d::Error);
        o.methods = {"SVR", "SVR"};
        CHECK_THROWS_WITH_AS(experiments::validate(o), doctest::Contains("named twice"), r4d::Error);
        o.methods.clear();
        CHECK_THROWS_WITH_AS(experiments::validate(o), doctest::Contains("no method"), r4d::Error);
    }
    SUBCASE("root") {
        o.root.clear();
        CHECK_THROWS_WITH_AS(experiments::compare_kitti_geometry(o), doctest::Contains("no KITTI root"), r4d::Error);
    }
}

TEST_CASE("SVR with libsvm's defaults on raw pixels") {
    const auto o = baselines::libsvm_default_svr_options();
    CHECK(o.C == 1.0);
    CHECK(o.gamma == 0.5);
    CHECK(o.epsilon == 0.1);
    CHECK_FALSE(o.standardise);
    const auto train = test::pinhole_frames(200, 1);
    const auto val = test::pinhole_frames(60, 2);
    baselines::SVR raw(o), tuned;
    raw.fit(train);
    tuned.fit(train);
    const auto er = eval::evaluate(raw, val), et = eval::evaluate(tuned, val);
    MESSAGE("pinhole world: libsvm defaults abs_rel " << er.metrics.abs_rel << ", tuned " << et.metrics.abs_rel);
    CHECK(std::isfinite(er.metrics.abs_rel));
    // The unscaled, untuned SVR is clearly worse than the standardised, tuned one.
    CHECK(er.metrics.abs_rel > 2 * et.metrics.abs_rel);
}

TEST_CASE("the KITTI comparison's protocol options, quick size") {
    const auto root = test::kitti_dir();
    if (!std::filesystem::is_directory(root / "label_2")) {
        MESSAGE("no KITTI labels at " << root << ": skipping");
        return;
    }
    experiments::KittiGeometryOptions o;
    o.root = root;
    o.folds = test::kitti_folds();  // quick: the first fold only, folds 1-4 -> fold 0
    o.quick = true;
    o.methods = {"SVR"};
    const auto clean_report = experiments::compare_kitti_geometry(o);
    const auto& clean = clean_report.folds.at(0);
    REQUIRE(clean.methods.size() == 1);
    CHECK(clean.methods[0].name == "SVR");
    CHECK(clean.eval_overlap.targets == clean.eval_targets);
    CHECK(clean.eval_overlap.mean_iou == 1.0);
    o.box_noise = 0.1;
    const auto noisy_report = experiments::compare_kitti_geometry(o);
    const auto& noisy = noisy_report.folds.at(0);
    const auto again = experiments::compare_kitti_geometry(o).folds.at(0);
    CHECK(noisy.eval_targets == clean.eval_targets);
    CHECK(noisy_report.box_noise == 0.1);
    MESSAGE("quick KITTI eval, box noise 0.1: mean IoU " << noisy.eval_overlap.mean_iou);
    CHECK(noisy.eval_overlap.mean_iou > 0.7);
    CHECK(noisy.eval_overlap.mean_iou < 0.78);
    const auto j = experiments::box_noise_json(noisy_report);
    CHECK(j["fraction"] == 0.1);
    CHECK(j["eval_target_mean_iou"] == noisy.eval_overlap.mean_iou);
    CHECK(j["eval_target_share_iou_ge_0.7"] == noisy.eval_overlap.share_at_threshold);
    CHECK(noisy.methods[0].evaluation.metrics.abs_rel == again.methods[0].evaluation.metrics.abs_rel);  // seeded
    CHECK(noisy.methods[0].evaluation.metrics.abs_rel > clean.methods[0].evaluation.metrics.abs_rel);   // exact boxes help
    o.box_noise = 0;
    o.baseline_training = experiments::BaselineTraining::all_distances;
    o.methods = {"DisNet", "SVR"};
    const auto all = experiments::compare_kitti_geometry(o).folds.at(0);
    REQUIRE(all.methods.size() == 2);
    CHECK(all.methods[0].name == "DisNet");
    CHECK(all.methods[1].name == "SVR");
    CHECK(all.methods[1].evaluation.metrics.abs_rel != clean.methods[0].evaluation.metrics.abs_rel);  // other data
    CHECK(all.methods[1].evaluation.metrics.count == clean.methods[0].evaluation.metrics.count);     // same eval
}

#include <doctest/doctest.h>

#include <r4d/estimator.hpp>
#include <r4d/data/sequence_frames.hpp>
#include <r4d/references/track_history.hpp>
#include <r4d/sim/dataset.hpp>
#include <r4d/stream/sequence.hpp>
#include <r4d/train/trainer.hpp>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <set>
#include <span>
#include <filesystem>

#include "allocation_counter.hpp"
#include "estimator_checks.hpp"
#include "toy.hpp"

using namespace r4d;
namespace fs = std::filesystem;

namespace {

using GeoR4D = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoDistance<16>>,
                         fusion::Attention<2, 16>, heads<AbsoluteHead, RelativeHead>>;
using GeoNA = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoDistance<16>>,
                        fusion::Mean, heads<AbsoluteHead>>;
using GeoSeparate = Estimator<backbone::None, nodes<BoxEmbedding<8>>,
                              edges<ReferenceEmbedding<BoxEmbedding<8>>, GeoDistance<8>>, fusion::Nearest,
                              heads<BasicAbsoluteHead<16>, BasicRelativeHead<16>>>;
using GeoRelative = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoDistance<16>>,
                              fusion::Mean, heads<RelativeHead>>;
using GeoTargetOnly = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<>, fusion::Mean, heads<AbsoluteHead>>;
using RatioR4D = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoRatio<16>>,
                           fusion::Attention<2, 16>, heads<BasicAbsoluteHead<32>, BasicRelativeHead<32>>>;
using TrustR4D = Estimator<backbone::None, nodes<BoxEmbedding<16>>,
                           edges<SharedReference, GeoRatio<16>, ReferenceConfidence<8>>, fusion::Attention<2, 16>,
                           heads<BasicAbsoluteHead<32>, BasicRelativeHead<32>>>;

using TemporalR4D = Estimator<backbone::None, nodes<BoxEmbedding<16>>,
                              edges<SharedReference, GeoRatio<16>, TemporalFeatures<8>>, fusion::Attention<2, 16>,
                              heads<BasicAbsoluteHead<32>, BasicRelativeHead<32>>>;
using TemporalLaplace = Estimator<backbone::None, nodes<BoxEmbedding<16>>,
                                  edges<SharedReference, GeoRatio<16>, TemporalFeatures<8>>, fusion::Attention<2, 16>,
                                  heads<BasicLaplaceHead<32>, BasicRelativeHead<32>>>;

// Toy frames whose targets have tracks and whose references include each target's own past
// (measured, and an estimate with a spread) beside the present ones.
std::vector<Frame> toy_frames_with_history(int n, std::uint64_t seed) {
    auto frames = test::toy_frames(n, seed);
    Rng rng(seed + 1);
    for (Frame& f : frames) {
        for (std::size_t t = 0; t < f.targets.size(); ++t) {
            Target& target = f.targets[t];
            target.track = int(t) + 7;
            const double then = *target.distance * rng.uniform(0.5, 0.9), grow = *target.distance / then;
            const Box2D& b = target.box;
            const double cx = b.center_x(), cy = b.center_y(), h = b.height() * grow, w = b.width() * grow;
            const Box2D past_box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2);
            const bool measured = t % 2 == 0;
            f.references.push_back({past_box, then, measured ? past_kind() : estimate_kind(), 0.9, "Car",
                                    PastObservation{target.track, rng.uniform(0.1, 5.0), rng.uniform(0.0, 40.0), measured,
                                                    measured ? 0.0 : 0.05 * then}});
        }
    }
    return frames;
}

// A head kind the library does not have, written against the DistanceHead contract alone: it
// predicts log(distance / scale) from the head input and takes an L2 loss in log space. Composing
// it into an Estimator touches no library file.
class LogDistanceHead {
public:
    static constexpr std::string_view name = "log_distance";
    static std::string signature() { return "LogDistanceHead"; }
    void setup(const SetupInfo& info, Rng& rng) { mlp_ = nn::MLP<>({info.pair_width, 16, 1}, rng, {.norm = false, .last_activation = false}); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
    }
    void forward(const HeadInput& in) { out_ = &mlp_.forward(in.targets); }
    struct Scratch {
        nn::MLP<>::Scratch mlp;
        const Matrix* out = nullptr;
    };
    void infer(const HeadInput& in, Scratch& s) const { s.out = &mlp_.infer(in.targets, s.mlp); }
    double distance(const HeadInput& in, int t, const Scratch& s) const {
        return std::exp((*s.out)(t, 0)) * in.distance_scale;
    }
    void describe(const HeadInput&, int, TargetPrediction&, const Scratch&) const {}
    HeadLoss loss(const HeadInput&, const Matrix& labels, const LossWeights& w, HeadGrads& d) {
        const Matrix diff = *out_ - labels.array().log().matrix();
        const double n = static_cast<double>(diff.rows());
        d.targets += mlp_.backward(diff * static_cast<float>(2.0 * w.absolute / n));
        return {diff.squaredNorm() / n, w.absolute};
    }

private:
    nn::MLP<> mlp_;
    const Matrix* out_ = nullptr;
};
using GeoLog = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoDistance<16>>,
                         fusion::Mean, heads<LogDistanceHead, RelativeHead>>;
// R4D-Relative is a type: the relative head first (it predicts), the absolute head auxiliary.
using GeoR4DRelative = Estimator<backbone::None, nodes<BoxEmbedding<16>>, edges<SharedReference, GeoDistance<16>>,
                                 fusion::Attention<2, 16>, heads<RelativeHead, AbsoluteHead>>;

using test::check_estimator_gradients;
using test::pointers;

}  // namespace

TEST_CASE("every geometry-only composition passes the gradient check end to end") {
    // One target without references, others with 1..4, and augmentation offsets.
    auto frames = test::toy_frames(3, 11);
    frames[0].references.clear();
    const std::vector<double> offsets{30.0, -20.0, 5.0, 0.0, 12.0, -7.0};
    SUBCASE("attention, both heads") {
        GeoR4D est;
        check_estimator_gradients(est, frames, offsets);
    }
    SUBCASE("mean") {
        GeoNA est;
        check_estimator_gradients(est, frames);
    }
    SUBCASE("separate reference weights, nearest reference") {
        GeoSeparate est;
        check_estimator_gradients(est, frames);
    }
    SUBCASE("target only") {
        GeoTargetOnly est;
        check_estimator_gradients(est, frames);
    }
    SUBCASE("ratio geo-distance features (GeoRatio), both heads") {
        RatioR4D est;
        check_estimator_gradients(est, frames, offsets);
    }
    SUBCASE("with the references' confidence and kind (ReferenceConfidence)") {
        TrustR4D est;
        check_estimator_gradients(est, frames, offsets);
    }
    SUBCASE("with the tracks' own past as references (TemporalFeatures)") {
        TemporalR4D est;
        auto with_history = toy_frames_with_history(3, 11);
        with_history[0].references.clear();
        check_estimator_gradients(est, with_history, offsets);
    }
}

TEST_CASE("temporal pair features: zero for present references, the size-ratio rule for a track's own past; "
          "a past observation pairs with its own track only") {
    const auto frames = toy_frames_with_history(4, 5);
    const Frame& f = frames[1];
    const graph::Graph g = graph::build(f, {});
    const Matrix x = graph::temporal_features(g);
    int own = 0;
    for (int p = 0; p < g.pairs(); ++p) {
        const int ti = g.pair_target[p], ri = g.pair_ref[p];
        const PastObservation& o = g.ref_past[ri];
        if (o.track < 0) {
            CHECK(x.row(p).isZero());
            continue;
        }
        CHECK(x(p, 0) == 1.0f);
        CHECK(x(p, 1) == (o.measured ? 1.0f : 0.0f));
        CHECK(g.target_track[ti] == o.track);  // another track's past is no reference of this target
        ++own;
        // The toy's boxes scale as 1 / distance: both ratio rules give the target's distance.
        for (int k : {4, 5})
            CHECK(g.ref_distance[ri] + x(p, k) * graph::default_distance_scale ==
                  doctest::Approx(*f.targets[std::size_t(ti)].distance).epsilon(1e-4));
        CHECK(x(p, 6) * graph::default_distance_scale == doctest::Approx(-o.ego_advance).epsilon(1e-4));
        CHECK(x(p, 8) == doctest::Approx(o.spread / g.ref_distance[ri]));
    }
    CHECK(own == 2);
    // Distance augmentation shifts the pairs' distances, not the changes these features carry.
    const std::vector<double> offsets(f.targets.size(), 37.5);
    CHECK(graph::temporal_features(graph::build(f, {}, offsets)) == x);
    CHECK(graph::geo_ratio_features(graph::build(f, {}, offsets)) != graph::geo_ratio_features(g));
}

TEST_CASE("a head kind of the user's own (log-distance) composes, passes the gradient check and learns") {
    GeoLog est;
    const auto names = nn::parameter_names(est);
    CHECK(std::count_if(names.begin(), names.end(), [](const std::string& n) {
              return n.starts_with("heads.log_distance.mlp.");
          }) == 4);
    CHECK(est.signature().find("heads<LogDistanceHead,RelativeHead<256>>") != std::string::npos);
    Rng rng(9);
    const std::vector<Frame> frames{test::toy_frame(rng, 0, 3), test::toy_frame(rng, 1, 2)};
    check_estimator_gradients(est, frames);

    const auto train = test::toy_frames(120, 31), val = test::toy_frames(40, 32);
    train::TrainerOptions opt{.epochs = 8, .batch_frames = 8, .lr = 3e-3, .warmup_iters = 10};
    opt.progress = train::TrainerOptions::Progress::never;
    const auto report = train::Trainer<GeoLog>(opt).fit(est, train, val);
    CHECK(report.epochs.back().train_loss < 0.5 * report.epochs.front().train_loss);
    const auto all = pointers(train);
    const auto step = est.train_step(std::span<const Frame* const>(all).subspan(0, 4));
    CHECK(step.heads.size() == 2);
    CHECK(step.of("log_distance") > 0);
    CHECK(step.total == doctest::Approx(step.of("log_distance") + step.of("relative")));
    // The distance is the log head's: exp of its output, never the relative head's.
    const auto p = est.predict(val[0]);
    REQUIRE(!p.empty());
    CHECK(std::isfinite(p[0].distance));
    CHECK(p[0].relative.size() == p[0].references.size());
}

TEST_CASE("R4D-Relative (heads<RelativeHead, AbsoluteHead>) predicts sum_p w_p (d_ref + relative)") {
    GeoR4DRelative est;
    Rng rng(4);
    const Frame f = test::toy_frame(rng, 0, 4);
    const auto p = est.predict(f);
    REQUIRE(p.size() == 2);
    for (const auto& t : p) {
        REQUIRE(t.relative.size() == t.references.size());
        double expected = 0;
        for (std::size_t k = 0; k < t.references.size(); ++k)
            expected += t.weights[k] * (f.references[static_cast<std::size_t>(t.references[k])].distance + t.relative[k]);
        CHECK(t.distance == doctest::Approx(std::max(expected, est.options().min_distance)).epsilon(1e-6));
    }
    GeoR4D same_parts;  // the same parts in another role order: the same parameters
    CHECK(nn::parameter_names(est) != nn::parameter_names(same_parts));
    CHECK(nn::parameter_count(est) == nn::parameter_count(same_parts));
}

TEST_CASE("without a CNN trunk the inference engine is moot: r4d's own code runs whatever is asked") {
    GeoR4D est;
    CHECK(est.inference_engine() == nn::Engine::reference);
    CHECK(est.set_weight_precision(nn::Precision::fp32, nn::Engine::onednn) == nn::Precision::fp32);
    CHECK(est.inference_engine() == nn::Engine::reference);
}

TEST_CASE("attention fusion alone passes the gradient check") {
    fusion::Attention<2, 8> att;
    Rng rng(3);
    att.setup(SetupInfo{.pair_width = 6}, rng);
    // Pairs [set's own row (gathered) | 4 dense columns], as the estimator builds them. (ReLU
    // kinks make finite differences of this tiny net data-dependent: the data keeps clear of them.)
    Rng data(11);
    Matrix own(4, 2), rest(7, 4);
    for (Matrix* m : {&own, &rest})
        for (Eigen::Index i = 0; i < m->size(); ++i) m->data()[i] = static_cast<float>(data.uniform(-1, 1));
    const std::vector<int> set_of_pair{0, 0, 0, 2, 3, 3, 3};
    nn::PairRows pairs(7);
    pairs.add_gathered(own, set_of_pair);
    pairs.add_dense(rest);
    const nn::Sets sets(std::vector<Eigen::Index>{0, 3, 3, 4, 7});  // sizes 3, 0, 1, 3
    nn::PairGrads d_pairs;
    Matrix d_own, d_rest;
    const auto report = nn::gradcheck(
        att, [&] { return Matrix(att.forward(pairs, sets)); },
        [&](const Matrix& dy) {
            d_pairs.reset(pairs);
            att.backward(dy, d_pairs);
            d_own = d_pairs[0];
            d_rest = d_pairs[1];
        },
        {nn::grad_input("own", own, d_own), nn::grad_input("rest", rest, d_rest)});
    CHECK_MESSAGE(report.passed, report.summary());
    att.forward(pairs, sets);
    const Matrix& w = att.weights();
    CHECK(w.middleRows(0, 3).sum() == doctest::Approx(1.0));
    CHECK(w(3, 0) == doctest::Approx(1.0));
    CHECK(w.middleRows(4, 3).sum() == doctest::Approx(1.0));
    CHECK(att.forward(pairs, sets).row(1).isZero());  // the empty set

    // The factorised first layer gives what the materialised pair matrix gives.
    const Matrix factorised = att.forward(pairs, sets), factorised_w = att.weights();
    const Matrix whole = pairs.dense();
    nn::PairRows dense(7);
    dense.add_dense(whole);
    CHECK((att.forward(dense, sets) - factorised).cwiseAbs().maxCoeff() < 1e-5f);
    CHECK((att.weights() - factorised_w).cwiseAbs().maxCoeff() < 1e-6f);
}

TEST_CASE("predict handles zero, one and many references without NaN") {
    GeoR4D est;
    est.set_graph({.max_refs = 5});
    Rng rng(5);
    for (int refs : {0, 1, 3, 40}) {
        CAPTURE(refs);
        Frame f = test::toy_frame(rng, 0, refs);
        const auto p = est.predict(f);
        REQUIRE(p.size() == 2);
        for (const auto& t : p) {
            CHECK(std::isfinite(t.distance));
            CHECK(t.distance >= est.options().min_distance);
            CHECK(t.references.size() == static_cast<std::size_t>(std::min(refs, 5)));
            CHECK(t.relative.size() == t.references.size());
            if (refs > 0) {
                double sum = 0;
                for (double w : t.weights) sum += w;
                CHECK(sum == doctest::Approx(1.0));
            }
        }
    }
    SUBCASE("nearest references are chosen") {
        Frame f = test::toy_frame(rng, 0, 0, 1);
        const Box2D& tb = f.targets[0].box;
        for (int i = 0; i < 10; ++i) {
            const double dx = 10.0 * (i + 1);
            f.references.push_back({Box2D(tb.x1() + dx > 300 ? 1 : tb.x1() + dx, tb.y1(),
                                          (tb.x1() + dx > 300 ? 1 : tb.x1() + dx) + 4, tb.y1() + 4),
                                    20.0 + i, ReferenceKind::radar, 0.5});
        }
        est.set_graph({.max_refs = 2});
        const auto p = est.predict(f);
        CHECK(p[0].references == std::vector<int>{0, 1});
    }
    SUBCASE("a reference at the target's position") {
        Frame f = test::toy_frame(rng, 0, 0, 1);
        f.references.push_back({f.targets[0].box, 50.0, ReferenceKind::map, 1.0});
        CHECK(std::isfinite(est.predict(f)[0].distance));
    }
}

TEST_CASE("invalid frames are clear errors") {
    GeoR4D est;
    Rng rng(9);
    Frame f = test::toy_frame(rng, 0, 2);
    SUBCASE("zero-area target") {
        f.targets[0].box = Box2D(10, 10, 10, 20);
        CHECK_THROWS_WITH_AS(est.predict(f), doctest::Contains("zero area"), r4d::Error);
    }
    SUBCASE("box outside the image") {
        f.references[0].box = Box2D(400, 10, 420, 20);
        CHECK_THROWS_WITH_AS(est.predict(f), doctest::Contains("outside"), r4d::Error);
    }
    SUBCASE("non-finite reference distance") {
        f.references[1].distance = std::numeric_limits<double>::quiet_NaN();
        CHECK_THROWS_WITH_AS(est.predict(f), doctest::Contains("reference distance"), r4d::Error);
    }
    SUBCASE("no image size") {
        f.width = 0;
        CHECK_THROWS_WITH_AS(est.predict(f), doctest::Contains("image size"), r4d::Error);
    }
    SUBCASE("a camera the box features cannot use") {
        f.camera = Camera::pinhole(1e9, 1e9, 160, 48);
        CHECK_THROWS_WITH_AS(est.predict(f), doctest::Contains("focal length"), r4d::Error);
        f.camera = Camera::pinhole(300, 300, 160, 1e7);
        CHECK_THROWS_WITH_AS(est.predict(f), doctest::Contains("principal point"), r4d::Error);
    }
    SUBCASE("relative-only estimator and a target without references") {
        GeoRelative rel;
        f.references.clear();
        CHECK_THROWS_WITH_AS(rel.predict(f), doctest::Contains("at least one reference"), r4d::Error);
    }
    SUBCASE("training without ground truth") {
        f.targets[0].distance.reset();
        const Frame* p = &f;
        CHECK_THROWS_WITH_AS(est.train_step(std::span<const Frame* const>(&p, 1)), doctest::Contains("ground-truth"),
                             r4d::Error);
    }
    SUBCASE("training on a negative or zero ground truth") {
        const Frame* p = &f;
        for (double d : {-12.0, 0.0}) {
            f.targets[0].distance = d;
            CHECK_THROWS_WITH_AS(est.train_step(std::span<const Frame* const>(&p, 1)),
                                 doctest::Contains("needs a finite positive ground-truth distance"), r4d::Error);
        }
    }
}

TEST_CASE("an empty frame gives no predictions") {
    GeoR4D est;
    Frame f;
    f.id = "empty";
    f.width = 100;
    f.height = 50;
    CHECK(est.predict(f).empty());
}

TEST_CASE("save and load round trip; another composition is refused by name") {
    const auto dir = std::filesystem::temp_directory_path() / "r4d_test_estimator";
    std::filesystem::create_directories(dir);
    const auto path = dir / "geo.safetensors";
    GeoR4D a({.seed = 1}), b({.seed = 2});
    Rng rng(4);
    const Frame f = test::toy_frame(rng, 0, 3);
    a.save(path);
    CHECK(a.predict(f)[0].distance != b.predict(f)[0].distance);
    b.load(path);
    CHECK(a.predict(f)[0].distance == b.predict(f)[0].distance);
    GeoNA other;
    CHECK_THROWS_WITH_AS(other.load(path), doctest::Contains("Attention<2,16>"), r4d::Error);
    CHECK_THROWS_WITH_AS(other.load(path), doctest::Contains("Mean"), r4d::Error);
}

TEST_CASE("training: references beat the target-only estimator on the toy world; runs are deterministic") {
    // 1 thread assumed (the test build does not enable OpenMP).
    const auto train = test::toy_frames(160, 21);
    const auto val = test::toy_frames(60, 22);
    train::TrainerOptions opt{.epochs = 12, .batch_frames = 8, .lr = 3e-3, .warmup_iters = 20};
    opt.progress = train::TrainerOptions::Progress::never;

    GeoR4D r4d;
    train::Trainer<GeoR4D> trainer(opt);
    const auto report = trainer.fit(r4d, train, val);
    const double first = report.epochs.front().train_loss, last = report.epochs.back().train_loss;
    const auto r4d_eval = eval::evaluate(r4d, val);

    GeoTargetOnly alone;
    train::Trainer<GeoTargetOnly> trainer2(opt);
    trainer2.fit(alone, train, val);
    const auto alone_eval = eval::evaluate(alone, val);
    MESSAGE("toy world: loss " << first << " -> " << last << "; val abs_rel R4D " << r4d_eval.metrics.abs_rel
                               << " vs target-only " << alone_eval.metrics.abs_rel);
    CHECK(last < 0.5 * first);
    CHECK(r4d_eval.metrics.abs_rel < 0.75 * alone_eval.metrics.abs_rel);

    GeoR4D again;
    train::Trainer<GeoR4D>(opt).fit(again, train, val);
    bool identical = true;
    std::vector<Matrix> wa, wb;
    r4d.visit_parameters([&](const std::string&, nn::Parameter& p) { wa.push_back(p.value); });
    again.visit_parameters([&](const std::string&, nn::Parameter& p) { wb.push_back(p.value); });
    for (std::size_t i = 0; i < wa.size(); ++i) identical = identical && (wa[i].array() == wb[i].array()).all();
    CHECK(identical);
    CHECK(eval::evaluate(again, val).predictions == r4d_eval.predictions);
}

TEST_CASE("training with reference dropout and box jitter: deterministic, learns, checks its options") {
    const auto train = test::toy_frames(120, 31);
    const auto val = test::toy_frames(40, 32);
    train::TrainerOptions opt{.epochs = 10, .batch_frames = 8, .lr = 3e-3, .warmup_iters = 20};
    opt.progress = train::TrainerOptions::Progress::never;
    opt.reference_dropout = 0.5;
    opt.box_jitter = 0.02;
    RatioR4D a, b;
    const auto ra = train::Trainer<RatioR4D>(opt).fit(a, train);
    train::Trainer<RatioR4D>(opt).fit(b, train);
    CHECK(eval::evaluate(a, val).predictions == eval::evaluate(b, val).predictions);  // seeded
    CHECK(ra.epochs.back().train_loss < 0.5 * ra.epochs.front().train_loss);
    CHECK(eval::evaluate(a, val).metrics.abs_rel < 0.25);
    opt.reference_dropout = 1.0;  // would drop every reference
    CHECK_THROWS_AS(train::Trainer<RatioR4D>{opt}, r4d::Error);
    opt.reference_dropout = 0;
    opt.box_jitter = 0.6;
    CHECK_THROWS_AS(train::Trainer<RatioR4D>{opt}, r4d::Error);
}

TEST_CASE("predict allocates only its results after a warm-up call on a frame of the same size") {
    Rng rng(9);
    GeoR4D est;
    for (int refs : {12, 0}) {
        CAPTURE(refs);
        const Frame f = test::toy_frame(rng, 0, refs, 3);
        CHECK(test::predict_allocations(est, f) == test::result_allocations(f, 3));
    }
}

namespace {
// Records what the trainer feeds it: which frames, in which batches.
struct RecordingEstimator {
    nn::Parameter w{1, 1};
    std::vector<std::string> seen;
    bool mixed_sizes = false;
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(nn::join(prefix, "w"), w);
    }
    void train(bool) {}
    StepLosses train_step(std::span<const Frame* const> batch, std::span<const double>, const LossWeights&) {
        for (const Frame* f : batch) {
            seen.push_back(f->id);
            mixed_sizes |= f->width != batch.front()->width || f->height != batch.front()->height;
        }
        return {.total = 1.0};
    }
    void save(const std::filesystem::path&) {}
    struct Prediction {
        double distance = 1;
    };
    std::vector<std::vector<Prediction>> predict(std::span<const Frame* const> frames) {  // fit's validation
        std::vector<std::vector<Prediction>> out;
        for (const Frame* f : frames) out.emplace_back(f->targets.size());
        return out;
    }
};
}  // namespace

TEST_CASE("the trainer trains every frame once per epoch, in batches of one image size") {
    auto frames = test::toy_frames(17, 41);
    for (std::size_t i = 0; i < frames.size(); i += 3) frames[i].width = 640, frames[i].height = 192;
    train::TrainerOptions opt{.epochs = 3, .batch_frames = 4, .warmup_iters = 0};
    opt.progress = train::TrainerOptions::Progress::never;
    RecordingEstimator est;
    train::Trainer<RecordingEstimator>(opt).fit(est, frames);
    CHECK_FALSE(est.mixed_sizes);
    REQUIRE(est.seen.size() == 3 * frames.size());
    for (const Frame& f : frames) CHECK(std::count(est.seen.begin(), est.seen.end(), f.id) == 3);
}

TEST_CASE("distance augmentation leaves the targets of a frame without references at their label") {
    Rng rng(4);
    std::vector<Frame> frames{test::toy_frame(rng, 0, 3), test::toy_frame(rng, 1, 2), test::toy_frame(rng, 2, 2)};
    frames[1].references.clear();
    const auto batch = pointers(frames);
    for (const bool per_frame : {false, true}) {
        CAPTURE(per_frame);
        Rng a(11), b(11);
        const auto offsets = train::draw_offsets(batch, train::Augmentation{200, per_frame}, a);
        REQUIRE(offsets.size() == frames[0].targets.size() + frames[1].targets.size() + frames[2].targets.size());
        // The same draws as with references everywhere, zero for the reference-less frame.
        std::vector<Frame> with_refs = frames;
        with_refs[1].references = frames[0].references;
        const auto expected = train::draw_offsets(pointers(with_refs), train::Augmentation{200, per_frame}, b);
        std::size_t i = 0;
        for (std::size_t f = 0; f < frames.size(); ++f)
            for (std::size_t t = 0; t < frames[f].targets.size(); ++t, ++i) {
                if (f == 1) CHECK(offsets[i] == 0.0);
                else CHECK(offsets[i] == expected[i]);
                if (f != 1) CHECK(offsets[i] != 0.0);
            }
    }
}

// `count` small synthetic drives of `seconds` each in a fresh temporary folder `name`.
static fs::path small_drives(const std::string& name, double seconds, std::uint64_t seed, int count) {
    const fs::path root = fs::temp_directory_path() / name;
    fs::remove_all(root);
    sim::WorldSettings cfg;
    cfg.width = 320, cfg.height = 96, cfg.supersample = 1;
    sim::write_sequences(root, cfg, sim::SequenceSettings{seconds, 10}, seed, count, 0);
    return root;
}

TEST_CASE("r4d::Stream fed frame by frame equals the batch path on the same history; keeps its own estimates") {
    const fs::path root = small_drives("r4d_test_estimator_stream", 8.0, 21, 1);
    const data::Sequence seq = data::read_sequence(root, "0000");
    data::SequenceFrameOptions batch_options;
    batch_options.history = TrackHistoryOptions{.measured = 2, .estimates = 0};

    // With box noise: the stream's measurements must carry the camera's noisy boxes, as the batch's past does.
    batch_options.box_noise = 0.05;
    const std::vector<Frame> batch = data::sequence_frames(seq, batch_options);
    REQUIRE(batch.size() > 20);
    const std::vector<StreamFrame> inputs = stream_frames(seq, batch_options);
    REQUIRE(inputs.size() == seq.frames.size());

    TemporalR4D est;
    Stream<TemporalR4D> stream(est, {.history = *batch_options.history, .own_estimates = false});
    std::size_t b = 0;
    int compared = 0, with_past = 0;
    for (const StreamFrame& in : inputs) {
        const bool in_batch = b < batch.size() && batch[b].id == in.id;
        CHECK(in.targets.empty() != in_batch);
        for (const Reference& r : in.references) CHECK(!r.past);
        const auto streamed = stream.push(in);
        if (!in_batch) continue;
        const Frame& seen = stream.last_frame();
        REQUIRE(seen.references.size() == batch[b].references.size());
        for (std::size_t r = 0; r < seen.references.size(); ++r) {
            CHECK(seen.references[r].distance == batch[b].references[r].distance);
            CHECK(seen.references[r].box == batch[b].references[r].box);
            CHECK(seen.references[r].past.has_value() == batch[b].references[r].past.has_value());
            if (seen.references[r].past) {
                ++with_past;
                CHECK(seen.references[r].past->age == doctest::Approx(batch[b].references[r].past->age).epsilon(1e-12));
                CHECK(seen.references[r].past->ego_advance == batch[b].references[r].past->ego_advance);
            }
        }
        const auto direct = est.predict(batch[b]);
        REQUIRE(direct.size() == streamed.size());
        for (std::size_t t = 0; t < direct.size(); ++t) CHECK(streamed[t].distance == direct[t].distance);
        ++compared, ++b;
    }
    CHECK(b == batch.size());
    CHECK(compared > 20);
    CHECK(with_past > 0);

    // With its own estimates (run_stream) the frames gain "estimate" references of the targets' own tracks.
    const std::vector<Frame> seen = run_stream(est, inputs, {.history = TrackHistoryOptions{.measured = 2, .estimates = 1}});
    REQUIRE(seen.size() == batch.size());
    int estimates = 0;
    for (const Frame& f : seen)
        for (const Reference& r : f.references)
            if (r.kind == estimate_kind()) {
                ++estimates;
                REQUIRE(r.past);
                CHECK_FALSE(r.past->measured);
                CHECK(std::any_of(f.targets.begin(), f.targets.end(), [&](const Target& t) { return t.track == r.past->track; }));
            }
    CHECK(estimates > 0);
    // A stream holds a track's latest estimates only (TrackHistory reads no older ones), and every
    // LiDAR measurement within reach (the drive is shorter than max_age).
    Stream<TemporalR4D> bounded(est, {.history = TrackHistoryOptions{.measured = 2, .estimates = 3}});
    std::size_t measurements = 0;
    std::set<int> tracked;
    for (const StreamFrame& in : inputs) {
        bounded.push(in);
        measurements += in.measurements.size();
        for (const Target& t : in.targets)
            if (t.track >= 0) tracked.insert(t.track);
        CHECK(bounded.observations() <= measurements + 3 * tracked.size());
    }
    CHECK(bounded.observations() > measurements);
    StreamFrame back = inputs.front();
    back.time = 0;
    CHECK_THROWS_WITH_AS(stream.push(back), doctest::Contains("does not follow the previous frame"), r4d::Error);
    fs::remove_all(root);
}

TEST_CASE("a streamed estimate carries the head's raw spread: calibrating the spread leaves the stream's references as they were") {
    const fs::path root = small_drives("r4d_test_estimator_raw_spread", 6.0, 23, 1);
    const data::Sequence seq = data::read_sequence(root, "0000");
    data::SequenceFrameOptions o;
    o.history = TrackHistoryOptions{.measured = 2, .estimates = 2};
    const std::vector<StreamFrame> inputs = stream_frames(seq, o);
    TemporalLaplace est;
    const StreamOptions own{.history = *o.history, .own_estimates = true};
    const auto estimate_spreads = [&] {
        std::vector<double> out;
        for (const Frame& f : run_stream(est, inputs, own))
            for (const Reference& r : f.references)
                if (r.kind == estimate_kind()) out.push_back(r.past->spread);
        return out;
    };
    const std::vector<double> raw = estimate_spreads();
    REQUIRE(!raw.empty());
    for (double v : raw) CHECK(v > 0);
    SpreadCalibration wider;
    wider.below.factor = wider.above.factor = 3;
    est.calibrate_spread(wider);
    CHECK(estimate_spreads() == raw);
    // while the predictions' own spreads did widen
    const Frame f = run_stream(est, inputs, own).back();
    const auto p = est.predict(f);
    REQUIRE(!p.empty());
    CHECK(p[0].spread.mean() > 2 * p[0].raw_spread);
    fs::remove_all(root);
}

TEST_CASE("streamed_training_frames: each half of the drives streamed, with estimates, by a model of the other half") {
    const fs::path root = small_drives("r4d_test_estimator_streamed_training", 4.0, 22, 3);
    const std::vector<data::Sequence> drives = data::read_sequences(root, "trainval");
    REQUIRE(drives.size() == 3);
    const data::SequenceFrameOptions options;
    const auto prefixes = [](const std::vector<Frame>& frames) {
        std::set<std::string> p;
        for (const Frame& f : frames) p.insert(f.id.substr(0, f.id.rfind('/')));
        return p;
    };
    std::vector<std::set<std::string>> fitted;
    const std::vector<Frame> frames = streamed_training_frames(
        drives, options, {.history = TrackHistoryOptions{.estimates = 2}, .own_estimates = true}, [&](std::vector<Frame> fit) {
            for (const Frame& f : fit)
                for (const Reference& r : f.references) CHECK((!r.past || r.past->measured));  // the batch path's past only
            fitted.push_back(prefixes(fit));
            return std::make_unique<TemporalR4D>();
        });
    REQUIRE(fitted.size() == 2);
    CHECK(fitted[0] == std::set<std::string>{drives[0].id, drives[2].id});
    CHECK(fitted[1] == std::set<std::string>{drives[1].id});
    // Every frame with targets once, half 0's streamed drive (drive 1) first, with estimates among the references.
    const std::vector<Frame> all = data::sequence_frames(drives, options);
    REQUIRE(frames.size() == all.size());
    CHECK(frames.front().id.starts_with(drives[1].id + "/"));
    CHECK(prefixes(frames) == prefixes(all));
    CHECK(std::any_of(frames.begin(), frames.end(), [](const Frame& f) {
        return std::any_of(f.references.begin(), f.references.end(), [](const Reference& r) { return r.kind == estimate_kind(); });
    }));
    CHECK_THROWS_WITH_AS(streamed_training_frames(std::span(drives).first(1), options, {}, [](std::vector<Frame>) {
                             return std::make_unique<TemporalR4D>();
                         }),
                         doctest::Contains("needs two drives or more"), r4d::Error);
    fs::remove_all(root);
}

#pragma once
// The geometry-only comparison on real KITTI labels (what `r4d-reproduce kitti` runs): SVR,
// DisNet, R4D-NA and R4D, trained on one split and evaluated on another, both under the paper's
// pseudo long-range rule (targets: Car, Van, Truck at z >= 40 m; references: the vehicles nearer).
//
// The labels come without images, so the R4D estimators have no backbone: BoxEmbedding nodes
// (the box's size and class, shared by targets and references), SharedReference + GeoRatio
// edges, Mean (R4D-NA) or Attention (R4D) fusion, both heads; distance augmentation (off or the
// paper's KITTI sigma, 50 m, chosen per fold) and reference dropout in training. Frames are
// 1242 x 375 (KITTI's usual size; the labels carry none) unless the frame's image exists, whose
// size is then used.
//
// Protocol options (KittiGeometryOptions; docs/results.md shows what each moves): detector-like
// box noise on every box of train and eval (box_noise.hpp), the baselines trained on every
// vehicle at any distance instead of the long-range targets, and the SVR with libsvm's raw
// defaults. The defaults follow what the paper states: given (label) boxes, every method trained
// on the pseudo long-range training targets.
//
// The protocol: drive-disjoint cross-validation. The fold files (KittiGeometryOptions::folds, a
// required input: the repository's are tools/kitti_splits/fold_0..4.txt, made by `r4d-kitti
// splits`, data/drive_groups.hpp) deal KITTI's train split into five folds that share no drive;
// every fold is evaluated once by methods trained on the other four, and the report gives each
// method's mean and standard deviation over the folds. Every hyper-parameter of every
// method is chosen inside the training side: each outer fold trains every candidate
// (kitti_candidates) on three of its four training folds and keeps the one with the lowest Abs
// Rel on the fourth (the next fold in order), then trains that one on all four. A single
// train -> eval run (e.g. KITTI's train -> val, the paper's protocol, on a root that has the val
// labels) validates on a drive-disjoint fifth of the train split instead. Each run reports a
// 1-nearest-neighbour memoriser (eval/memoriser.hpp) as its leak check.
//
// An experiment, not a baseline: it combines the baselines, the estimators, the trainer and the
// evaluation, so it sits above all of them (experiments/). Link r4d::baselines (libsvm, for the SVR).
#include <nlohmann/json.hpp>

#include <array>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <algorithm>
#include <functional>
#include <limits>
#include <string>
#include <string_view>
#include <optional>
#include <unordered_set>
#include <vector>

#include "r4d/baselines/box_overlap.hpp"
#include "r4d/baselines/disnet.hpp"
#include "r4d/baselines/svr.hpp"
#include "r4d/data/drive_groups.hpp"
#include "r4d/data/pseudo_long_range.hpp"
#include "r4d/estimator.hpp"
#include "r4d/eval/evaluate.hpp"
#include "r4d/eval/memoriser.hpp"
#include "r4d/eval/table.hpp"
#include "r4d/models/recipes.hpp"
#include "r4d/train/trainer.hpp"

namespace r4d::experiments {

// The geometry-only estimators of the comparison (models.hpp): box sizes and classes as node
// features, the geo-distance cues in ratios and logs (GeoRatio) as the pair feature.
using KittiR4D = models::GeometryR4D;
using KittiR4DNA = models::GeometryR4DNA;
using KittiR4DLaplace = models::GeometryR4DLaplace;  // R4D with an uncertainty head

// The pseudo long-range frames of one split of a KITTI root, sized (see the top), without images.
inline std::vector<Frame> load_pseudo_long_range_frames(const std::filesystem::path& root, std::string_view split,
                                                        const data::PseudoLongRangeRule& rule = {}) {
    const kitti::Dataset dataset(root, split);
    std::vector<Frame> frames;
    for (auto& kept : data::build_pseudo_long_range(dataset, rule)) frames.push_back(std::move(kept.frame));
    return frames;
}

// What the target-only baselines (SVR, DisNet) train on.
enum class BaselineTraining {
    long_range,     // the pseudo long-range targets of the train split (what R4D trains on too)
    all_distances,  // every vehicle of the train split at any distance (Zhu & Fang's KITTI setup)
};
// How the SVR is configured.
enum class SvrSetup {
    tuned,            // standardised features, C and gamma chosen per fold inside train (kitti_candidates)
    libsvm_defaults,  // raw pixels, libsvm's defaults (libsvm_default_svr_options)
};

inline const std::vector<std::string>& kitti_method_names() {
    static const std::vector<std::string> names{"SVR", "DisNet", "R4D-NA", "R4D", "R4D-Laplace"};
    return names;
}

struct KittiGeometryOptions {
    std::filesystem::path root;
    // Cross-validation: every fold is evaluated once, by methods trained on all the other folds.
    // Empty: one train_split -> eval_split run (e.g. KITTI's train -> val on a root that has the
    // val labels). Splits are ImageSets names or files; either the folds or the two splits are
    // required (validate()).
    std::vector<std::string> folds;
    std::string train_split, eval_split;
    data::PseudoLongRangeRule rule{};
    double sigma = 50.0;  // metres: the distance augmentation of both R4D estimators
    // Protocol options (docs/results.md, kitti section, for what each moves). The defaults are the
    // paper's stated setting: exact given boxes, every method trained on the pseudo long-range
    // training targets.
    double box_noise = 0;  // edge jitter, fraction of the box side (box_noise.hpp), train and eval
    BaselineTraining baseline_training = BaselineTraining::long_range;
    SvrSetup svr_setup = SvrSetup::tuned;
    std::vector<std::string> methods = kitti_method_names();  // which to run, a subset, in this order
    // CI size: the first fold only, the first 300 / 120 frames of its sides and short training
    // (well under a minute).
    bool quick = false;
    std::uint64_t seed = 1;
    train::TrainerOptions::Progress progress = train::TrainerOptions::Progress::automatic;
    std::function<void(const std::string&)> log;  // one line per finished method, when set
};

struct MethodResult {
    std::string name{};
    // Metrics, per-range bins, targets (evaluation.metrics.count), mean inference latency
    // (batches of 8 frames) and, with an uncertainty head (R4D-Laplace), the spreads and
    // intervals, calibrated by `calibration` (fitted on out-of-fold predictions of the training
    // folds, calibration_pool: never on the fold reported).
    eval::Evaluation evaluation{};
    double train_seconds = 0;
    std::string setting{};  // the hyper-parameters chosen on the inner validation fold
    std::vector<std::pair<std::string, double>> selection{};  // each candidate's inner-validation Abs Rel
    // With an uncertainty head: the same frames with every reference removed.
    std::optional<eval::Evaluation> without_references{};
    SpreadCalibration calibration{};
    std::vector<Spread> raw_spreads{}, raw_spreads_without_references{};  // before the calibration, per target
    eval::FixedPercentage baseline{};  // the fixed-percentage intervals, k fitted where `calibration` was
    // What `calibration` and `baseline` were fitted on: the out-of-fold predictions of the training
    // folds (select_and_run), per target.
    struct Pool {
        std::vector<double> predictions, truths;
        std::vector<Spread> raw;
    } calibration_pool{};
};

// One train -> eval run: a fold of the cross-validation, or the single split.
struct FoldResult {
    std::string eval_split;
    std::size_t train_frames = 0, train_targets = 0, eval_frames = 0, eval_targets = 0;
    baselines::TargetBoxOverlap eval_overlap;  // the eval target boxes the methods saw against the labels'
    double memoriser_lt10 = 0;  // the leak check (eval/memoriser.hpp) of this train -> eval pair
    std::vector<MethodResult> methods;  // in the order of KittiGeometryOptions::methods
};

struct KittiGeometryReport {
    double box_noise = 0;
    std::vector<FoldResult> folds;
    std::vector<eval::MetricsSummary> summary;  // one per method: mean and sd over the folds
};

// The hyper-parameter candidates of each method. Every outer fold chooses among them by Abs Rel
// on an inner validation fold carved, drive-disjoint, from its training side (never from the
// fold it reports): the ranges are what earlier runs found near the best, the choice is the
// protocol's.
struct Candidate {
    std::string label;
    baselines::SvrOptions svr;
    baselines::DisNetOptions disnet;
    train::TrainerOptions r4d;
};

inline std::vector<Candidate> kitti_candidates(const std::string& method, const KittiGeometryOptions& o) {
    std::vector<Candidate> list;
    const auto add = [&](std::string label, auto&& set) {
        Candidate c{std::move(label), {}, {}, {}};
        set(c);
        list.push_back(std::move(c));
    };
    if (method == "SVR") {
        if (o.svr_setup == SvrSetup::libsvm_defaults)
            return {{"libsvm defaults", baselines::libsvm_default_svr_options(), {}, {}}};
        for (double C : {1.0, 10.0, 100.0})
            for (double gamma : {0.5, 2.0, 8.0})
                add(r4d::detail::concat("C ", C, ", gamma ", gamma), [&](Candidate& c) {
                    c.svr.C = C;
                    c.svr.gamma = gamma;
                    c.svr.seed = o.seed;
                });
    } else if (method == "DisNet") {
        for (int epochs : {100, 200})
            for (double lr : {1e-3, 3e-3})
                add(r4d::detail::concat(epochs, " epochs, lr ", lr), [&](Candidate& c) {
                    c.disnet.epochs = o.quick ? 30 : epochs;
                    c.disnet.lr = lr;
                    c.disnet.seed = o.seed;
                });
    } else {
        // Distance augmentation off or at the paper's KITTI sigma; half of the references dropped
        // from every training batch (without it the reference path memorised drives).
        for (double sigma : {0.0, o.sigma})
            add(r4d::detail::concat("sigma ", sigma, " m, reference dropout 0.5"), [&](Candidate& c) {
                train::TrainerOptions& t = c.r4d;
                t = models::kitti_geometry_recipe(sigma);
                if (o.quick) t.epochs = 20, t.warmup_iters = 10;
                t.seed = o.seed;
                t.progress = o.progress;
                t.label = method;
            });
    }
    return list;
}

// Targets in a list of frames.
inline std::size_t count_targets(std::span<const Frame> frames) {
    std::size_t n = 0;
    for (const Frame& f : frames) n += f.targets.size();
    return n;
}

namespace detail {

// An uncertainty head's calibration, applied after fitting, and the baseline it is compared with.
struct Calibration {
    SpreadCalibration spread{};
    eval::FixedPercentage baseline{};
};

template <class Fit, class Predictor>
MethodResult run_method(std::string name, Predictor& predictor, Fit&& fit, std::span<const Frame> eval_frames,
                        const KittiGeometryOptions& o, const Calibration& calibration = {}) {
    const auto t0 = std::chrono::steady_clock::now();
    fit();
    MethodResult r;
    r.name = std::move(name);
    r.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.evaluation = eval::evaluate(predictor, eval_frames);
    if constexpr (requires { predictor.calibrate_spread(calibration.spread); }) {
        if (r.evaluation.intervals) {
            // The raw spreads (an inner run's calibrate the outer run), then the spreads with the
            // calibration given; the same without references.
            r.raw_spreads = r.evaluation.spreads;
            std::vector<Frame> bare(eval_frames.begin(), eval_frames.end());
            for (Frame& f : bare) f.references.clear();
            r.raw_spreads_without_references = eval::evaluate(predictor, bare).spreads;
            predictor.calibrate_spread(calibration.spread);
            r.calibration = calibration.spread;
            r.baseline = calibration.baseline;
            r.evaluation = eval::evaluate(predictor, eval_frames);
            r.without_references = eval::evaluate(predictor, bare);
        }
    }
    const eval::Evaluation& e = r.evaluation;
    if (o.log)
        o.log(r4d::detail::concat(r.name, ": <10% ", e.metrics.lt10, "  abs_rel ", e.metrics.abs_rel, "  (", e.metrics.count,
                             " targets, trained in ", r.train_seconds, " s)"));
    return r;
}

template <class Est>
MethodResult run_estimator(std::string name, const train::TrainerOptions& t, std::span<const Frame> train,
                           std::span<const Frame> eval_frames, const KittiGeometryOptions& o,
                           const Calibration& calibration = {}) {
    Est est({.seed = o.seed});
    train::Trainer<Est> trainer(t);
    return run_method(std::move(name), est, [&] { trainer.fit(est, train); }, eval_frames, o, calibration);
}

// Frames for one method: what R4D trains on, what the target-only baselines train on (the same
// or every vehicle at any distance), what it is evaluated on.
struct Sides {
    std::span<const Frame> train, baseline_train, eval;
};

inline MethodResult run_candidate(const std::string& method, const Candidate& c, const Sides& s,
                                  const KittiGeometryOptions& o, const Calibration& calibration = {}) {
    if (method == "SVR") {
        baselines::SVR svr(c.svr);
        return run_method(method, svr, [&] { svr.fit(s.baseline_train); }, s.eval, o);
    }
    if (method == "DisNet") {
        baselines::DisNet disnet(c.disnet);
        return run_method(method, disnet, [&] { disnet.fit(s.baseline_train); }, s.eval, o);
    }
    if (method == "R4D-NA") return run_estimator<KittiR4DNA>(method, c.r4d, s.train, s.eval, o);
    if (method == "R4D-Laplace") return run_estimator<KittiR4DLaplace>(method, c.r4d, s.train, s.eval, o, calibration);
    return run_estimator<KittiR4D>(method, c.r4d, s.train, s.eval, o);
}

// Chooses the candidate with the lowest Abs Rel on `inner` (trained on its train sides), then
// trains it on `outer`'s and reports it there. An uncertainty head's spread is calibrated on the
// chosen candidate's out-of-fold predictions: its inner run on the inner validation fold and one
// run on each of `calibration` (the other folds of the training side, each held out in turn), so
// that every training drive is predicted once by a model that did not train on it; the
// fixed-percentage baseline is fitted on the same predictions. Never on the fold reported.
inline MethodResult select_and_run(const std::string& method, const Sides& inner, const Sides& outer,
                                   std::span<const Sides> calibration, const KittiGeometryOptions& o) {
    const auto candidates = kitti_candidates(method, o);
    std::size_t best = 0;
    std::vector<std::pair<std::string, double>> scores;
    std::vector<MethodResult> inner_runs;
    KittiGeometryOptions quiet = o;
    quiet.log = nullptr;
    if (candidates.size() > 1) {
        for (std::size_t i = 0; i < candidates.size(); ++i) {
            inner_runs.push_back(run_candidate(method, candidates[i], inner, quiet));
            scores.emplace_back(candidates[i].label, inner_runs.back().evaluation.metrics.abs_rel);
            if (scores[i].second < scores[best].second) best = i;
        }
    }
    Calibration fitted;
    MethodResult::Pool pool;
    if (!inner_runs.empty() && inner_runs[best].evaluation.intervals) {
        const auto add = [&](const MethodResult& r) {  // its calibration is the identity: the spreads are raw
            const eval::Evaluation& e = r.evaluation;
            pool.predictions.insert(pool.predictions.end(), e.predictions.begin(), e.predictions.end());
            pool.truths.insert(pool.truths.end(), e.ground_truths.begin(), e.ground_truths.end());
            pool.raw.insert(pool.raw.end(), r.raw_spreads.begin(), r.raw_spreads.end());
        };
        add(inner_runs[best]);
        for (const Sides& side : calibration) add(run_candidate(method, candidates[best], side, quiet));
        fitted = {eval::fit_spread_calibration(pool.predictions, pool.truths, pool.raw),
                  eval::fit_fixed_percentage(pool.predictions, pool.truths)};
    }
    MethodResult r = run_candidate(method, candidates[best], outer, o, fitted);
    r.calibration_pool = std::move(pool);
    r.setting = candidates[best].label;
    r.selection = std::move(scores);
    return r;
}

}  // namespace detail

inline void validate(const KittiGeometryOptions& o) {
    const char* where = "experiments::KittiGeometryOptions";
    require(!o.root.empty(), where, "no KITTI root given");
    require(o.folds.empty() ? !o.train_split.empty() && !o.eval_split.empty() : o.folds.size() >= 2, where,
            "give at least two folds, or a train and an eval split");
    check_box_noise_fraction(o.box_noise);
    require(!o.methods.empty(), where, "no method chosen");
    const auto& known = kitti_method_names();
    for (std::size_t i = 0; i < o.methods.size(); ++i) {
        require(std::find(known.begin(), known.end(), o.methods[i]) != known.end(), where, "unknown method '",
                o.methods[i], "' (known: SVR, DisNet, R4D-NA, R4D, R4D-Laplace)");
        require(std::find(o.methods.begin(), o.methods.begin() + static_cast<std::ptrdiff_t>(i), o.methods[i]) ==
                    o.methods.begin() + static_cast<std::ptrdiff_t>(i),
                where, "method '", o.methods[i], "' named twice");
    }
}

namespace detail {

// Frames whose id is (or, with `inside` false, is not) in `ids`.
inline std::vector<Frame> frames_with_ids(std::span<const Frame> frames, const std::vector<std::string>& ids,
                                          bool inside) {
    const std::unordered_set<std::string> set(ids.begin(), ids.end());
    std::vector<Frame> out;
    for (const Frame& f : frames)
        if (set.contains(f.id) == inside) out.push_back(f);
    return out;
}

// One outer fold: `inner_ids` are the training frames that validate the hyper-parameters;
// `other_ids` the rest of the training side's drive folds, each held out in turn to calibrate an
// uncertainty head on out-of-fold predictions.
inline FoldResult run_fold(std::vector<Frame> train, std::vector<Frame> eval_frames, std::vector<Frame> baseline_train,
                           const std::vector<std::string>& inner_ids,
                           const std::vector<std::vector<std::string>>& other_ids, std::string eval_split,
                           const KittiGeometryOptions& o) {
    const auto cap = [&](std::vector<Frame>& frames, std::size_t n) {
        if (o.quick && frames.size() > n) frames.resize(n);
    };
    cap(train, 300);
    cap(eval_frames, 120);
    cap(baseline_train, 300);
    require(!train.empty() && !eval_frames.empty(), "experiments::compare_kitti_geometry",
            "a split has no frame with a target (", train.size(), " train frames, ", eval_frames.size(),
            " eval frames of '", eval_split, "')");
    // Independent noise streams for the three frame sets, all from the one seed.
    const std::vector<Frame> eval_labels = eval_frames;
    apply_box_noise(train, o.box_noise, o.seed ^ 0xb0c5ULL);
    apply_box_noise(eval_frames, o.box_noise, o.seed ^ 0xe7a1ULL);
    apply_box_noise(baseline_train, o.box_noise, o.seed ^ 0xa11dULL);
    if (baseline_train.empty()) baseline_train = train;
    // The inner split: validation frames from inner_ids, fitting frames the rest of the train side.
    const auto inner_val = frames_with_ids(train, inner_ids, true);
    const auto inner_fit = frames_with_ids(train, inner_ids, false);
    const auto inner_baseline_fit = frames_with_ids(baseline_train, inner_ids, false);
    require(!inner_val.empty() && !inner_fit.empty(), "experiments::compare_kitti_geometry",
            "the inner validation split of '", eval_split, "' is empty on one side (", inner_val.size(), " / ",
            inner_fit.size(), " frames)");
    const Sides inner{inner_fit, inner_baseline_fit, inner_val}, outer{train, baseline_train, eval_frames};
    std::vector<std::vector<Frame>> held_out;  // per fold of other_ids: its fitting side, its baseline's, its frames
    std::vector<Sides> calibration;
    for (const auto& ids : other_ids) {
        held_out.push_back(frames_with_ids(train, ids, false));
        held_out.push_back(frames_with_ids(baseline_train, ids, false));
        held_out.push_back(frames_with_ids(train, ids, true));
    }
    for (std::size_t i = 0; i < other_ids.size(); ++i)
        if (!held_out[3 * i + 2].empty() && !held_out[3 * i].empty())
            calibration.push_back({held_out[3 * i], held_out[3 * i + 1], held_out[3 * i + 2]});
    FoldResult fold{std::move(eval_split),
                    train.size(),
                    count_targets(train),
                    eval_frames.size(),
                    count_targets(eval_frames),
                    baselines::target_box_overlap(eval_labels, eval_frames),
                    eval::memoriser_metrics(train, eval_frames).lt10,
                    {}};
    for (const std::string& m : o.methods) fold.methods.push_back(select_and_run(m, inner, outer, calibration, o));
    return fold;
}

// A split's frames dealt into five drive-disjoint folds (data/drive_groups.hpp): the first
// validates a single train -> eval run's hyper-parameters, all five calibrate its uncertainty head.
inline std::vector<std::vector<std::string>> drive_fold_ids(const std::filesystem::path& root, const std::string& split,
                                                            const data::PseudoLongRangeRule& rule) {
    const auto d = data::drive_folds(kitti::Dataset(root, split), rule, 5);
    std::vector<std::vector<std::string>> ids(5);
    for (std::size_t i = 0; i < d.records.size(); ++i) ids[static_cast<std::size_t>(d.fold[i])].push_back(d.records[i].id);
    return ids;
}

}  // namespace detail

inline KittiGeometryReport compare_kitti_geometry(const KittiGeometryOptions& o) {
    validate(o);
    // Every vehicle a target: a cutoff below any label's z turns the rule into "all distances".
    data::PseudoLongRangeRule all = o.rule;
    all.cutoff = std::numeric_limits<double>::min();
    const bool all_distances = o.baseline_training == BaselineTraining::all_distances;
    const auto load = [&](const std::string& split, bool every_vehicle) {
        return load_pseudo_long_range_frames(o.root, split, every_vehicle ? all : o.rule);
    };
    KittiGeometryReport report{o.box_noise, {}, {}};
    if (o.folds.empty()) {
        const auto ids = detail::drive_fold_ids(o.root, o.train_split, o.rule);
        report.folds.push_back(detail::run_fold(load(o.train_split, false), load(o.eval_split, false),
                                                all_distances ? load(o.train_split, true) : std::vector<Frame>{},
                                                ids.front(), {ids.begin() + 1, ids.end()}, o.eval_split, o));
    } else {
        std::vector<std::vector<Frame>> folds, baseline_folds;
        std::vector<std::vector<std::string>> fold_ids;
        for (const std::string& f : o.folds) {
            folds.push_back(load(f, false));
            baseline_folds.push_back(all_distances ? load(f, true) : std::vector<Frame>{});
            if (o.quick)  // CI size: a part of each fold (run_fold caps the sides further)
                for (auto* v : {&folds.back(), &baseline_folds.back()}) v->resize(std::min<std::size_t>(v->size(), 120));
            fold_ids.push_back(kitti::Dataset(o.root, f).ids());
        }
        for (std::size_t k = 0; k < folds.size(); ++k) {
            std::vector<Frame> train, baseline_train;
            for (std::size_t j = 0; j < folds.size(); ++j) {
                if (j == k) continue;
                train.insert(train.end(), folds[j].begin(), folds[j].end());
                baseline_train.insert(baseline_train.end(), baseline_folds[j].begin(), baseline_folds[j].end());
            }
            if (o.log) o.log(r4d::detail::concat("fold ", k + 1, "/", folds.size(), ": evaluating on ", o.folds[k]));
            // The next fold validates the hyper-parameters of this one (inside its training side);
            // with the others it calibrates an uncertainty head.
            const std::size_t next = (k + 1) % folds.size();
            std::vector<std::vector<std::string>> others;
            for (std::size_t j = 0; j < folds.size(); ++j)
                if (j != k && j != next) others.push_back(fold_ids[j]);
            report.folds.push_back(detail::run_fold(std::move(train), folds[k], std::move(baseline_train),
                                                    fold_ids[next], others, o.folds[k], o));
            if (o.quick) break;  // CI size: one fold
        }
    }
    for (std::size_t m = 0; m < o.methods.size(); ++m) {
        std::vector<eval::Metrics> per_fold;
        for (const FoldResult& f : report.folds) per_fold.push_back(f.methods[m].evaluation.metrics);
        report.summary.push_back(eval::summarise(o.methods[m], per_fold));
    }
    return report;
}

// results.json's "box_noise" field: the fraction and how detector-like it made the eval boxes.
inline nlohmann::json box_noise_json(const KittiGeometryReport& r) {
    const baselines::TargetBoxOverlap& ov = r.folds.front().eval_overlap;
    return {{"fraction", r.box_noise},
            {"eval_targets", ov.targets},
            {"eval_target_mean_iou", ov.mean_iou},
            {"eval_target_share_iou_ge_0.7", ov.share_at_threshold}};
}

// One results.json entry: the method row of the metrics schema (eval/table.hpp: name, the
// evaluation's keys, train_seconds) with "setting" and "selection" (candidate -> inner Abs Rel).
inline eval::MethodRow method_row(const MethodResult& r) { return {r.name, r.evaluation, r.train_seconds}; }

template <class Json>
void to_json(Json& j, const MethodResult& r) {
    j = Json(method_row(r));
    j["setting"] = r.setting;
    j["selection"] = Json::object();
    for (const auto& [label, abs_rel] : r.selection) j["selection"][label] = abs_rel;
}

}  // namespace r4d::experiments

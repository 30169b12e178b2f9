// r4d-reproduce: the paper's tables, by training, on the synthetic world and on real KITTI labels.
//
//   r4d-reproduce demo [--out DIR] [--quick] [--resume]
//   r4d-reproduce sim [--root DIR] --table NAME --out DIR [--scale quick|standard|full]
//       [--reference-dropout P] [--box-noise F] [--resume]
//   r4d-reproduce kitti --root DIR [--folds DIR | --train-split A --eval-split B] --out DIR [--quick]
//       [--box-noise F] [--baseline-training long-range|all-distances] [--svr tuned|libsvm-defaults]
//       [--methods SVR,DisNet,R4D-NA,R4D,R4D-Laplace]
//
// Every run writes results.json (one entry per method: name, lt5, lt10, lt15, abs_rel, sq_rel,
// rmse, rmse_log, targets, train_seconds, latency_ms_per_target) and results.md into --out.
// See docs/results.md for the tables this produced and the commands.
#include <r4d/baselines/disnet.hpp>
#include <r4d/baselines/kitti_geometry.hpp>
#include <r4d/baselines/svr.hpp>
#include <r4d/data/frames.hpp>
#include <r4d/estimator.hpp>
#include <r4d/models.hpp>
#include <r4d/sim/dataset.hpp>
#include <r4d/train/trainer.hpp>

#include "common/figures.hpp"
#include "common/tool.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <future>
#include <limits>
#include <iostream>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace fs = std::filesystem;
using namespace r4d;
using nlohmann::json;

namespace {

constexpr const char* usage =
    "usage: r4d-reproduce demo [--out DIR] [--quick] [--resume]\n"
    "       r4d-reproduce sim [--root DIR] --table main|sources|learning|embeddings|relative|refs|ood|sigma|camera|\n"
    "                         per-range|attention|dropout|uncertainty|all (or a comma-separated list) --out DIR\n"
    "                         [--scale quick|standard|full] [--reference-dropout P] [--box-noise F] [--resume]\n"
    "         --scale: quick (CI), standard (the world of --root, 14 epochs), full (docs/results.md:\n"
    "                  its own world in DIR/world unless --root, longer schedules)\n"
    "         --table dropout: the reference dropout candidates (choose on a development world)\n"
    "         --table uncertainty: the uncertainty head's intervals per condition (and calibration.svg)\n"
    "         --reference-dropout P: drop each reference of a training batch with probability P\n"
    "                                (default: the scale's)\n"
    "         --resume: continue an interrupted run of the same command from its training states in\n"
    "                   DIR/state (finished models are not trained again); without it they are cleared\n"
    "       r4d-reproduce kitti --root DIR [--folds DIR | --train-split A --eval-split B] --out DIR [--quick]\n"
    "                           [--box-noise F] [--baseline-training long-range|all-distances]\n"
    "                           [--svr tuned|libsvm-defaults] [--methods SVR,DisNet,R4D-NA,R4D,R4D-Laplace]\n"
    "         --folds DIR: cross-validation over DIR/fold_0.txt, fold_1.txt, ... (default tools/kitti_splits,\n"
    "                      the drive-disjoint folds of r4d-kitti splits): mean +- sd over the folds\n"
    "         --train-split A --eval-split B: one run instead (e.g. train -> val, the paper's protocol)\n"
    "         --box-noise F (sim and kitti): detector-like jitter of every box edge, F x the box side\n"
    "                                       (0 = exact labels)\n";

using tool::UsageError;

// ---- the models ------------------------------------------------------------------------------
// The named compositions are models.hpp's (R4D, R4D-NA, Zhu, the geometry-only KITTI model); the
// ablations below vary one part of them. The small trunk (ResNet-18 at base width 8, stopped after
// layer2: stride 8, 16 channels) trains on 2 cores in minutes at 320 x 96; the paper's ResNet-50
// layer3 is r4d::backbone::ResNet<50> with the default configuration.
using Trunk = models::SmallTrunk;
constexpr int D = models::width;  // ROI, union, box and geo-distance embedding widths
using Roi = RoiEmbedding<D>;
using Union = UnionEmbedding<D>;
using Geo = GeoDistance<D>;
using Box = BoxEmbedding<D>;
using Ratio = GeoRatio<D>;
using Heads = models::Heads;
using Attention = fusion::Attention<2, D>;
using Node = models::ImageNode;  // the ROI feature and the box geometry (models.hpp says why)

using Zhu = models::ZhuFang;
using R4D_NA = models::ImageR4DNA;
using R4D = models::ImageR4D;
using TargetOnly = Estimator<Trunk, Node, edges<>, fusion::Mean, heads<BasicAbsoluteHead<128>>>;
using WithReference = Estimator<Trunk, Node, edges<SharedReference>, Attention, Heads>;
using WithUnion = Estimator<Trunk, Node, edges<SharedReference, Union>, Attention, Heads>;
using WithGeo = Estimator<Trunk, Node, edges<SharedReference, Geo>, Attention, Heads>;
using R4D_Relative = Estimator<Trunk, Node, edges<SharedReference, Union, Geo>, fusion::Mean, heads<BasicRelativeHead<128>>>;
using R4D_OneRef = Estimator<Trunk, Node, edges<SharedReference, Union, Geo>, fusion::Nearest, Heads>;
// Where the accuracy goes: the paper's node (the ROI feature only); box geometry without images
// (the KITTI composition, and with the paper's pair features); image R4D with KITTI's ratio cues.
using R4D_PaperNode = Estimator<Trunk, nodes<Roi>, edges<SharedReference, Union, Geo>, Attention, Heads>;
using R4D_Geometry = models::GeometryR4D;
using R4D_GeometryGeo = Estimator<backbone::None, nodes<Box>, edges<SharedReference, Geo>, Attention, Heads>;
using R4D_RatioPairs = Estimator<Trunk, Node, edges<SharedReference, Union, Ratio>, Attention, Heads>;

// The size of a run. quick: CI (a 150-frame world); standard: the given world; full: the tables
// of docs/results.md (a larger world, longer schedules).
struct Scale {
    std::string name = "standard";
    int epochs = 14;
    int warmup = 40;          // warm-up iterations
    int frames = 600;         // worlds the command writes itself (ood, camera; full: the main world)
    int width = 320, height = 96;
    double sigma = 200;       // distance augmentation (the world spans 5-250 m like the paper's set)
    double reference_dropout = 0;  // each training batch's references dropped with this probability
    fs::path states;          // one training state per model (resumable); empty: none
    std::string table;        // the table being run (shown in the progress line)

    bool quick() const { return name == "quick"; }
    Scale in(const std::string& t) const {
        Scale s = *this;
        s.table = t;
        return s;
    }
};

Scale scale_named(const std::string& name) {
    Scale s;
    s.name = name;
    if (name == "quick") {
        s.frames = 150;  // a smaller world, the same training schedule
        s.warmup = 5;
    } else if (name == "full") {
        // 4000 frames: the 2000-frame learning curve had not flattened for the image models.
        s.frames = 4000;
        s.epochs = 20;
        s.reference_dropout = models::world_reference_dropout;
    } else if (name != "standard") {
        throw UsageError{"--scale is quick, standard or full, got '" + name + "'"};
    }
    return s;
}


// ---- data -----------------------------------------------------------------------------------
struct Split {
    std::vector<Frame> train, val;
};

sim::WorldSettings world_settings(const Scale& s, sim::Lighting lighting) {
    sim::WorldSettings w;
    w.width = s.width;
    w.height = s.height;
    w.lighting = lighting;
    return w;
}

// Writes a world unless one with the same settings and seed is there already.
void ensure_world(const fs::path& root, const sim::WorldSettings& settings, std::uint64_t seed, int frames) {
    if (fs::is_regular_file(root / "world.json")) {
        const auto info = sim::read_world_json(root);
        if (info.seed == seed && info.frames == frames && sim::to_json(info.settings) == sim::to_json(settings))
            return;
    }
    std::fprintf(stderr, "writing synthetic world %s (%d frames)\n", root.string().c_str(), frames);
    sim::write_dataset(root, settings, seed, frames, 0.25);
}

std::vector<Frame> load(const fs::path& root, const std::string& split) {
    data::FrameOptions opt;
    opt.load_images = true;
    opt.load_depth = true;
    return data::load_frames(root, split, opt);
}

// Loads both splits and says how many of their frames with targets have no reference.
Split load_world(const fs::path& root) {
    Split d{load(root, "train"), load(root, "val")};
    const auto without_references = [](const std::vector<Frame>& frames) {
        return std::count_if(frames.begin(), frames.end(),
                             [](const Frame& f) { return !f.targets.empty() && f.references.empty(); });
    };
    std::fprintf(stderr, "world %s: %zu train frames (%td with targets and no reference), %zu val frames (%td)\n",
                 root.string().c_str(), d.train.size(), without_references(d.train), d.val.size(),
                 without_references(d.val));
    return d;
}

// ---- results --------------------------------------------------------------------------------
struct Row {
    std::string name;
    eval::Evaluation ev;
    double train_seconds = 0;
    json extra = json::object();
};

json row_json(const Row& r) {
    const auto& m = r.ev.metrics;
    json j = {{"name", r.name},
              {"lt5", m.lt5},
              {"lt10", m.lt10},
              {"lt15", m.lt15},
              {"abs_rel", m.abs_rel},
              {"sq_rel", m.sq_rel},
              {"rmse", m.rmse},
              {"rmse_log", m.rmse_log},
              {"targets", m.count},
              {"train_seconds", r.train_seconds},
              {"latency_ms_per_target", r.ev.seconds_per_target * 1e3}};
    j["by_distance"] = r.ev.by_distance;
    if (r.ev.intervals) j["intervals"] = eval::interval_json(*r.ev.intervals);
    for (auto& [k, v] : r.extra.items()) j[k] = v;
    return j;
}

std::string markdown_table(const std::string& title, const std::vector<Row>& rows) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os << "### " << title << "\n\n| method | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log | targets | train s | ms/target |\n"
       << "|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const Row& r : rows) {
        const auto& m = r.ev.metrics;
        os.precision(1);
        os << "| " << r.name << " | " << 100 * m.lt5 << " | " << 100 * m.lt10 << " | " << 100 * m.lt15 << " | "
           << 100 * m.abs_rel << " | ";
        os.precision(2);
        os << m.sq_rel << " | " << m.rmse << " | ";
        os.precision(3);
        os << m.rmse_log << " | " << m.count << " | ";
        os.precision(1);
        os << r.train_seconds << " | ";
        os.precision(3);
        os << r.ev.seconds_per_target * 1e3 << " |\n";
    }
    os << "\n(shares and Abs Rel in %)\n\n";
    return os.str();
}

struct Report {
    fs::path out{};
    json tables = json::object();
    json fields = json::object();  // extra top-level results.json fields of one command
    std::string markdown{};

    void add(const std::string& key, const std::string& title, const std::vector<Row>& rows) {
        json list = json::array();
        for (const Row& r : rows) list.push_back(row_json(r));
        tables[key] = list;
        markdown += markdown_table(title, rows);
        std::cout << markdown_table(title, rows) << std::flush;
        write();
    }
    void write() const {
        fs::create_directories(out);
        json methods = json::array();
        for (auto& [key, list] : tables.items())
            for (const auto& m : list) {
                json e = m;
                e["table"] = key;
                methods.push_back(e);
            }
        json all = fields;
        all["methods"] = methods;
        all["tables"] = tables;
        io::write_text_atomically(out / "results.json", all.dump(2) + "\n");
        io::write_text_atomically(out / "results.md", "# r4d-reproduce results\n\n" + markdown);
    }
};

// Distance bins of the per-range breakdown: the world's targets reach 250 m.
const std::vector<double> world_bins{0, 40, 60, 80, 100, 150, std::numeric_limits<double>::infinity()};

// ---- intervals (the uncertainty head) ---------------------------------------------------------
// One line of an interval table: a model's intervals on one condition (or distance bin), as
// reported (calibrated) and before the calibration factor.
struct IntervalLine {
    std::string model, condition;
    double abs_rel = 0;
    eval::IntervalMetrics calibrated, raw;
    double factor = 1;  // the calibration: calibrated spread = factor x raw spread
};

std::string bin_label(double lo, double hi) {
    char s[64];
    if (std::isinf(hi)) std::snprintf(s, sizeof s, "%g+ m", lo);
    else std::snprintf(s, sizeof s, "%g-%g m", lo, hi);
    return s;
}

// The lines of per-target results (`spread` as reported, `raw` before the calibration `factor`):
// `condition` over all of them, or with `bins` one line per distance bin.
std::vector<IntervalLine> interval_lines(const std::string& model, const std::string& condition,
                                         std::span<const double> pred, std::span<const double> truth,
                                         std::span<const double> spread, std::span<const double> raw, double factor,
                                         const std::vector<double>& bins = {}) {
    std::vector<IntervalLine> lines;
    const auto add = [&](const std::string& cond, const std::vector<std::size_t>& idx) {
        if (idx.empty()) return;
        std::vector<double> p, t, sp, unc;
        for (std::size_t i : idx) p.push_back(pred[i]), t.push_back(truth[i]), sp.push_back(spread[i]), unc.push_back(raw[i]);
        lines.push_back({model, cond, eval::compute_metrics(p, t).abs_rel, eval::interval_metrics(p, t, sp),
                         eval::interval_metrics(p, t, unc), factor});
    };
    if (bins.empty()) {
        std::vector<std::size_t> all(pred.size());
        std::iota(all.begin(), all.end(), 0);
        add(condition, all);
    }
    for (std::size_t b = 0; b + 1 < bins.size(); ++b) {
        std::vector<std::size_t> idx;
        for (std::size_t i = 0; i < truth.size(); ++i)
            if (truth[i] >= bins[b] && truth[i] < bins[b + 1]) idx.push_back(i);
        add(bin_label(bins[b], bins[b + 1]), idx);
    }
    return lines;
}

json interval_lines_json(const std::vector<IntervalLine>& lines) {
    json out = json::array();
    for (const IntervalLine& l : lines)
        out.push_back({{"model", l.model}, {"condition", l.condition}, {"abs_rel", l.abs_rel}, {"factor", l.factor},
                       {"calibrated", eval::interval_json(l.calibrated)}, {"raw", eval::interval_json(l.raw)}});
    return out;
}

std::string interval_markdown(const std::string& title, const std::vector<IntervalLine>& lines) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(1);
    os << "### " << title << "\n\n| model | condition | targets | Abs Rel | 80 % covers | 90 % covers | 90 % width | "
       << "90 % width (m) | 90 % covers, uncalibrated | factor |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for (const IntervalLine& l : lines) {
        os << "| " << l.model << " | " << l.condition << " | " << l.calibrated.count << " | " << 100 * l.abs_rel << " | "
           << 100 * l.calibrated.coverage80 << " | " << 100 * l.calibrated.coverage90 << " | "
           << 100 * l.calibrated.width90 << " | " << l.calibrated.metres90 << " | " << 100 * l.raw.coverage90 << " | ";
        os.precision(2);
        os << l.factor << " |\n";
        os.precision(1);
    }
    os << "\n(shares, Abs Rel and widths in %; a width is the interval's length over the true distance; the factor "
          "multiplies the spread, fitted on held-out frames)\n\n";
    return os.str();
}

// ---- training runs --------------------------------------------------------------------------
train::TrainerOptions trainer_options(const Scale& s, const std::string& label, std::optional<double> sigma) {
    train::TrainerOptions t = models::world_image_recipe(s.epochs, sigma.value_or(0), s.reference_dropout);
    t.warmup_iters = s.warmup;
    t.label = s.table.empty() ? label : s.table + ": " + label;
    return t;
}

struct RunOptions {
    std::optional<double> sigma{};  // distance augmentation
    int max_refs = 50;
    int in_channels = 3;
    bool freeze_trunk = false;    // the trunk stays at its initialisation
    std::function<void(const Frame&, const std::vector<TargetPrediction>&, int)> inspect{};  // per val frame
};

template <class Est>
std::unique_ptr<Est> train_model(const std::string& name, const std::vector<Frame>& train, const Scale& s,
                                 const RunOptions& o, std::uint64_t seed, train::TrainReport& report,
                                 std::span<const Frame> val = {}) {
    EstimatorOptions eo;
    eo.graph.max_refs = o.max_refs;
    eo.seed = seed;
    eo.freeze_backbone = o.freeze_trunk;
    std::unique_ptr<Est> est;
    if constexpr (std::is_same_v<std::remove_cvref_t<decltype(std::declval<Est&>().backbone())>, Trunk>)
        est = std::make_unique<Est>(eo, models::small_trunk(seed, o.in_channels));
    else
        est = std::make_unique<Est>(eo);
    train::TrainerOptions t = trainer_options(s, name, o.sigma);
    t.seed = 6 + seed;  // the batch order and augmentation draws follow the seed too (seed 1: 7)
    if (!s.states.empty()) {
        // The state is named by the configuration (composition, options, schedule, training
        // frames): a configuration that recurs in several tables trains once, and a rerun with
        // --resume continues what an interrupt stopped.
        std::vector<const Frame*> frames;
        for (const Frame& f : train) frames.push_back(&f);
        const json configuration = {{"model", est->signature()},  {"max_refs", o.max_refs},
                                    {"freeze", o.freeze_trunk},    {"sigma", o.sigma ? *o.sigma : -1.0},
                                    {"reference_dropout", t.reference_dropout},
                                    {"epochs", t.epochs},          {"warmup", t.warmup_iters},
                                    {"seed", seed},                {"frames", train.size()},
                                    {"data", train::frames_digest(frames)}, {"val", val.size()}};
        fs::create_directories(s.states);
        t.resume = s.states / (train::digest(configuration.dump()) + ".safetensors");
    }
    report = train::Trainer<Est>(t).fit(*est, train, val);
    return est;
}

template <class Est>
Row evaluate_row(const std::string& name, Est& est, const Split& data, const RunOptions& o, double train_seconds) {
    Row r{name, eval::evaluate(est, data.val, 8, world_bins), train_seconds};
    if (o.inspect)
        for (std::size_t i = 0; i < data.val.size() && i < 3; ++i) o.inspect(data.val[i], est.predict(data.val[i]), int(i));
    return r;
}

template <class Est>
Row run(const std::string& name, const Split& data, const Scale& s, const RunOptions& o, std::uint64_t seed = 1) {
    train::TrainReport report;
    auto est = train_model<Est>(name, data.train, s, o, seed, report);
    return evaluate_row(name, *est, data, o, report.seconds);
}

// The CNN models of the main table, each trained once and evaluated in fp32 and then in bf16
// (oneDNN's bf16 trunk and bf16 ROI FCs, Estimator::set_weight_precision): the accuracy cost of
// bf16 inference. Where the build or the CPU has no bf16, the bf16 rows are left out (said once).
template <class Est>
void run_fp32_and_bf16(std::vector<Row>& rows, const std::string& name, const Split& data, const Scale& s,
                       const RunOptions& o) {
    train::TrainReport report;
    auto est = train_model<Est>(name, data.train, s, o, 1, report);
    rows.push_back(evaluate_row(name, *est, data, o, report.seconds));
    if (est->set_weight_precision(nn::Precision::bf16) == nn::Precision::bf16) {
        rows.push_back(evaluate_row(name + ", bf16", *est, data, {}, report.seconds));
    } else {
        static bool said = false;
        if (!std::exchange(said, true))
            std::fprintf(stderr, "main: no bf16 inference here (oneDNN in the build, AVX512_BF16 in the CPU): the bf16 rows are left out\n");
    }
}

template <class Model>
Row run_baseline(const std::string& name, Model model, const Split& data) {
    const auto t0 = std::chrono::steady_clock::now();
    model.fit(data.train);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return {name, eval::evaluate(model, data.val, 8, world_bins), seconds};
}

// The demo's attention picture: of the validation targets with at least two references, the one
// R4D estimates best and the one it estimates worst, each in its frame.
template <class Est>
void best_and_worst_picture(const Est& est, const std::vector<Frame>& val, const fs::path& path) {
    std::vector<figures::AttentionPanel> found(2);
    double best = std::numeric_limits<double>::infinity(), worst = -1;
    for (const Frame& f : val) {
        const auto pred = est.predict(f);
        for (std::size_t t = 0; t < pred.size(); ++t) {
            if (pred[t].references.size() < 2 || !f.targets[t].distance) continue;
            const double error = std::abs(pred[t].distance - *f.targets[t].distance) / *f.targets[t].distance;
            const auto caption = [&](const char* how) {
                char text[96];
                std::snprintf(text, sizeof text, "R4D estimates this target %s: %.1f %% off (validation frame %s)", how,
                              100 * error, f.id.c_str());
                return std::string(text);
            };
            if (error < best) best = error, found[0] = {&f, pred[t], t, caption("well")};
            if (error > worst) worst = error, found[1] = {&f, pred[t], t, caption("badly")};
        }
    }
    if (worst >= 0) figures::attention_picture(found, path);
}

// ---- the tables -----------------------------------------------------------------------------
void table_main(const Split& d, const Scale& all, Report& rep, const fs::path& out, bool with_picture) {
    const Scale s = all.in("main");
    std::vector<Row> rows;
    rows.push_back(run_baseline("SVR", baselines::SVR{}, d));
    rows.push_back(run_baseline("DisNet", baselines::DisNet{}, d));
    run_fp32_and_bf16<Zhu>(rows, "Zhu", d, s, {});
    run_fp32_and_bf16<Zhu>(rows, "Zhu + LiDAR", d, s, {.in_channels = 4});
    rows.push_back(run<R4D_Geometry>("R4D, geometry only (KITTI's ratio pairs)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_NA>("R4D-NA", d, s, {.sigma = s.sigma}));
    RunOptions o{.sigma = s.sigma};
    if (with_picture)
        o.inspect = [&](const Frame& f, const std::vector<TargetPrediction>& p, int i) {
            figures::attention_picture(f, p, out / ("attention_" + std::to_string(i) + ".png"));
        };
    run_fp32_and_bf16<R4D>(rows, "R4D", d, s, o);
    rep.add("main", "Main comparison (paper Tables 1 and 2)", rows);
}

// How sure a difference of Abs Rel between two models on the same targets is: the 95 % interval
// of Abs Rel(a) - Abs Rel(b) over 2000 paired bootstrap resamples of the validation targets.
std::pair<double, double> paired_abs_rel_interval(const eval::Evaluation& a, const eval::Evaluation& b) {
    require(a.ground_truths == b.ground_truths, "r4d-reproduce", "paired comparison of different targets");
    const std::size_t n = a.ground_truths.size();
    std::vector<double> gain(n);
    for (std::size_t i = 0; i < n; ++i)
        gain[i] = (std::abs(a.predictions[i] - a.ground_truths[i]) - std::abs(b.predictions[i] - b.ground_truths[i])) /
                  a.ground_truths[i];
    Rng rng(2022);
    std::vector<double> means;
    for (int r = 0; r < 2000; ++r) {
        double sum = 0;
        for (std::size_t i = 0; i < n; ++i) sum += gain[rng.below(n)];
        means.push_back(sum / static_cast<double>(n));
    }
    std::sort(means.begin(), means.end());
    return {means[50], means[1949]};
}

// Where the accuracy goes: the box-size baseline, geometry alone, the paper's node against R4D's
// (ROI + box geometry), KITTI's ratio cues, and a frozen (randomly initialised) trunk.
void table_sources(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("sources");
    std::vector<Row> rows;
    rows.push_back(run_baseline("DisNet (box size and class)", baselines::DisNet{}, d));
    rows.push_back(run<Zhu>("Zhu (ROI feature)", d, s, {}));
    rows.push_back(run<TargetOnly>("ROI feature + box geometry, no references", d, s, {}));
    rows.push_back(run<R4D_Geometry>("R4D, geometry only (ratio pairs)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_PaperNode>("R4D, paper node (ROI feature only)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("R4D (ROI feature + box geometry)", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_RatioPairs>("R4D, ratio pairs", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("R4D, frozen random trunk", d, s, {.sigma = s.sigma, .freeze_trunk = true}));
    // Image R4D against geometry-only R4D: the spread over training seeds and over targets.
    std::vector<double> image{rows[6].ev.metrics.abs_rel}, geometry{rows[3].ev.metrics.abs_rel},
        geometry_paper{rows[4].ev.metrics.abs_rel};
    for (std::uint64_t seed : {2, 3}) {
        const std::string of = ", seed " + std::to_string(seed);
        rows.push_back(run<R4D>("R4D (ROI feature + box geometry)" + of, d, s, {.sigma = s.sigma}, seed));
        image.push_back(rows.back().ev.metrics.abs_rel);
        rows.push_back(run<R4D_Geometry>("R4D, geometry only (ratio pairs)" + of, d, s, {.sigma = s.sigma}, seed));
        geometry.push_back(rows.back().ev.metrics.abs_rel);
        rows.push_back(run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)" + of, d, s, {.sigma = s.sigma}, seed));
        geometry_paper.push_back(rows.back().ev.metrics.abs_rel);
    }
    rep.add("sources", "Where the accuracy goes (issue 15)", rows);
    const auto mean_sd = [](const std::vector<double>& v) {
        double m = 0, q = 0;
        for (double x : v) m += x / static_cast<double>(v.size());
        for (double x : v) q += (x - m) * (x - m) / static_cast<double>(v.size() - 1);
        return std::pair{100 * m, 100 * std::sqrt(q)};
    };
    const auto [lo, hi] = paired_abs_rel_interval(rows[6].ev, rows[3].ev);
    const auto [plo, phi] = paired_abs_rel_interval(rows[6].ev, rows[4].ev);
    const auto [im, isd] = mean_sd(image);
    const auto [gm, gsd] = mean_sd(geometry);
    const auto [pm, psd] = mean_sd(geometry_paper);
    char text[1024];
    std::snprintf(text, sizeof text,
                  "Image R4D minus geometry-only R4D (seed 1), Abs Rel, with the 95 %% paired bootstrap interval over "
                  "the %zu validation targets: ratio pairs %+.2f points (%+.2f to %+.2f), paper pairs %+.2f points "
                  "(%+.2f to %+.2f). Over training seeds 1-3 (mean +- sd): image R4D %.2f +- %.2f, geometry only "
                  "with ratio pairs %.2f +- %.2f, with paper pairs %.2f +- %.2f.\n\n",
                  rows[6].ev.ground_truths.size(), 100 * (rows[6].ev.metrics.abs_rel - rows[3].ev.metrics.abs_rel),
                  100 * lo, 100 * hi, 100 * (rows[6].ev.metrics.abs_rel - rows[4].ev.metrics.abs_rel), 100 * plo,
                  100 * phi, im, isd, gm, gsd, pm, psd);
    rep.markdown += text;
    std::cout << text;
    rep.fields["image_minus_geometry"] = {{"ratio_pairs_abs_rel", rows[6].ev.metrics.abs_rel - rows[3].ev.metrics.abs_rel},
                                          {"ratio_pairs_bootstrap_95", {lo, hi}},
                                          {"paper_pairs_abs_rel", rows[6].ev.metrics.abs_rel - rows[4].ev.metrics.abs_rel},
                                          {"paper_pairs_bootstrap_95", {plo, phi}},
                                          {"image_seeds", image},
                                          {"geometry_ratio_seeds", geometry},
                                          {"geometry_paper_seeds", geometry_paper}};
    rep.write();
}

// Learning curves: validation Abs Rel after every epoch, and against the number of training frames.
void table_learning(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("learning");
    train::TrainReport report;
    train_model<R4D>("R4D, per epoch", d.train, s, {.sigma = s.sigma}, 1, report, d.val);
    std::ostringstream md;
    md << "### Learning curve: R4D's validation metrics after each epoch\n\n| epoch | <10% | Abs Rel | train loss |\n"
       << "|---|---|---|---|\n";
    json curve = json::array();
    md.setf(std::ios::fixed);
    for (const auto& e : report.epochs) {
        md.precision(1);
        md << "| " << e.epoch << " | " << 100 * e.val->lt10 << " | " << 100 * e.val->abs_rel << " | ";
        md.precision(4);
        md << e.train_loss << " |\n";
        curve.push_back({{"epoch", e.epoch}, {"lt10", e.val->lt10}, {"abs_rel", e.val->abs_rel}, {"train_loss", e.train_loss}});
    }
    rep.fields["learning_curve_epochs"] = curve;
    rep.markdown += md.str() + "\n";
    std::cout << md.str() << "\n";
    std::vector<Row> rows;
    for (int part : {8, 4, 2, 1}) {
        const Split sub{std::vector<Frame>(d.train.begin(), d.train.begin() + static_cast<std::ptrdiff_t>(d.train.size() / part)),
                        d.val};
        const std::string of = " (" + std::to_string(sub.train.size()) + " frames)";
        for (Row r : {run_baseline("DisNet" + of, baselines::DisNet{}, sub),
                      run<R4D_GeometryGeo>("R4D, geometry only (paper pairs)" + of, sub, s, {.sigma = s.sigma}),
                      run<R4D>("R4D" + of, sub, s, {.sigma = s.sigma})}) {
            r.extra["train_frames"] = sub.train.size();
            rows.push_back(std::move(r));
        }
    }
    rep.add("learning", "Learning curve: against the number of training frames", rows);
}

void table_embeddings(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("embeddings");
    std::vector<Row> rows;
    rows.push_back(run<TargetOnly>("target only", d, s, {}));
    rows.push_back(run<WithReference>("+ reference", d, s, {.sigma = s.sigma}));
    rows.push_back(run<WithUnion>("+ reference + union", d, s, {.sigma = s.sigma}));
    rows.push_back(run<WithGeo>("+ reference + geo-distance", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("all (R4D)", d, s, {.sigma = s.sigma}));
    rep.add("embeddings", "Embeddings (paper Table 3)", rows);
}

void table_relative(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("relative");
    std::vector<Row> rows;
    rows.push_back(run<Zhu>("Zhu, no augmentation", d, s, {}));
    rows.push_back(run<Zhu>("Zhu, augmentation", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_Relative>("R4D-Relative, no augmentation", d, s, {}));
    rows.push_back(run<R4D_Relative>("R4D-Relative, augmentation", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D_OneRef>("R4D-One-Ref, no augmentation", d, s, {}));
    rows.push_back(run<R4D_OneRef>("R4D-One-Ref, augmentation", d, s, {.sigma = s.sigma}));
    rows.push_back(run<R4D>("R4D, no augmentation", d, s, {}));
    rows.push_back(run<R4D>("R4D, augmentation", d, s, {.sigma = s.sigma}));
    rep.add("relative", "Relative distance and augmentation (paper Table 4)", rows);
}

void table_refs(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("refs");
    std::vector<Row> rows;
    for (int n : {0, 1, 2, 5, 10, 20, 50}) {
        Row r = run<R4D>("R4D, at most " + std::to_string(n) + " references", d, s, {.sigma = s.sigma, .max_refs = n});
        r.extra["max_refs"] = n;
        rows.push_back(std::move(r));
    }
    rep.add("refs", "Number of references and latency (paper Table 7)", rows);
}

void table_sigma(const Split& d, const Scale& all, Report& rep) {
    const Scale s = all.in("sigma");
    std::vector<Row> rows;
    rows.push_back(run<R4D>("R4D, no augmentation", d, s, {}));
    for (double sigma : {50.0, 100.0, 200.0, 400.0}) {
        Row r = run<R4D>("R4D, sigma " + std::to_string(int(sigma)) + " m", d, s, {.sigma = sigma});
        r.extra["sigma"] = sigma;
        rows.push_back(std::move(r));
    }
    rep.add("sigma", "Augmentation sigma (paper Table 6)", rows);
}

// Reference dropout (the full scale's recipe): chosen on a development world, never on a reported
// one. Each row also gives < 10 %, Abs Rel and RMSE of the validation targets with their frames'
// references removed: a frame whose every vehicle is beyond LiDAR's range has none, and few
// worlds have enough such frames to measure.
void table_dropout(const Split& d, const Scale& all, Report& rep) {
    std::vector<Frame> without = d.val;
    for (Frame& f : without) f.references.clear();
    std::vector<Row> rows;
    const auto add = [&]<class Est>(const std::string& name) {
        for (double p : {0.0, 0.25, 0.5}) {
            Scale s = all.in("dropout");
            s.reference_dropout = p;
            const std::string of = ", reference dropout " + std::to_string(p).substr(0, 4);
            train::TrainReport report;
            auto est = train_model<Est>(name + of, d.train, s, {.sigma = s.sigma}, 1, report);
            Row r = evaluate_row(name + of, *est, d, {}, report.seconds);
            r.extra["reference_dropout"] = p;
            const eval::Metrics& m = eval::evaluate(*est, without, 8, world_bins).metrics;
            r.extra["without_references"] = {{"lt10", m.lt10}, {"abs_rel", m.abs_rel}, {"rmse", m.rmse}};
            const eval::Metrics& v = r.ev.metrics;
            std::fprintf(stderr,
                         "dropout: %s: < 10 %% %.1f, Abs Rel %.1f %%, RMSE %.2f m; references removed: < 10 %% %.1f, "
                         "Abs Rel %.1f %%, RMSE %.2f m\n",
                         (name + of).c_str(), 100 * v.lt10, 100 * v.abs_rel, v.rmse, 100 * m.lt10, 100 * m.abs_rel, m.rmse);
            rows.push_back(std::move(r));
        }
    };
    add.template operator()<R4D_Geometry>("R4D, geometry only (ratio pairs)");
    add.template operator()<R4D_GeometryGeo>("R4D, geometry only (paper pairs)");
    add.template operator()<R4D>("R4D");
    rep.add("dropout", "Reference dropout", rows);
}

void table_per_range(const Split& d, const Scale& all, Report& rep, const fs::path& out) {
    const Scale s = all.in("per-range");
    std::vector<Row> rows;
    run_fp32_and_bf16<Zhu>(rows, "Zhu", d, s, {});
    run_fp32_and_bf16<Zhu>(rows, "Zhu + LiDAR", d, s, {.in_channels = 4});
    rows.push_back(run<R4D>("R4D", d, s, {.sigma = s.sigma}));
    std::vector<figures::RangeSeries> series;
    for (const Row& r : rows) series.push_back({r.name, r.ev.by_distance});
    figures::per_range_chart(series, out / "per_range.svg");
    rep.add("per_range", "Per-range (paper Figure 5; chart: per_range.svg)", rows);
}

void table_attention(const Split& d, const Scale& all, Report& rep, const fs::path& out) {
    const Scale s = all.in("attention");
    train::TrainReport report;
    auto r4d = train_model<R4D>("R4D", d.train, s, {.sigma = s.sigma}, 1, report);
    for (std::size_t i = 0; i < d.val.size() && i < 3; ++i)
        figures::attention_picture(d.val[i], r4d->predict(d.val[i]), out / ("attention_" + std::to_string(i) + ".png"));
    best_and_worst_picture(*r4d, d.val, out / "attention_best_worst.png");
    rep.add("attention", "Attention pictures (paper Figure 8: attention_*.png)", {evaluate_row("R4D", *r4d, d, {}, report.seconds)});
}

// Table 5: trained on day frames only (once per model), evaluated on day, dawn/dusk and night.
void table_ood(const fs::path& worlds, const Scale& all, Report& rep) {
    const Scale s = all.in("ood");
    const fs::path day = worlds / "day";
    ensure_world(day, world_settings(s, sim::Lighting::day), 11, s.frames);
    const Split train = load_world(day);
    std::vector<std::pair<std::string, std::vector<Frame>>> domains{{"day", train.val}};
    for (const auto& [name, lighting] : {std::pair{"dawn_dusk", sim::Lighting::dawn_dusk}, {"night", sim::Lighting::night}}) {
        const fs::path root = worlds / name;
        ensure_world(root, world_settings(s, lighting), 12, std::max(20, s.frames / 4));
        domains.emplace_back(name, load(root, "trainval"));
    }
    train::TrainReport zhu_report, r4d_report;
    auto zhu = train_model<Zhu>("Zhu, day", train.train, s, {}, 1, zhu_report);
    auto r4d = train_model<R4D>("R4D, day", train.train, s, {.sigma = s.sigma}, 1, r4d_report);
    std::vector<Row> rows;
    for (const auto& [name, frames] : domains) {
        rows.push_back({"Zhu, " + name, eval::evaluate(*zhu, frames, 8, world_bins), zhu_report.seconds});
        rows.push_back({"R4D, " + name, eval::evaluate(*r4d, frames, 8, world_bins), r4d_report.seconds});
    }
    rep.add("ood", "Trained on day, evaluated per lighting (paper Table 5)", rows);
}

// r4d's own: trained on one camera (focal length, mounting height), evaluated on another.
void table_camera(const fs::path& worlds, const Scale& all, Report& rep) {
    const Scale s = all.in("camera");
    sim::WorldSettings a = world_settings(s, sim::Lighting::mixed), b = a;
    a.focal_scale = {0.52, 0.55};
    a.camera_height = {1.3, 1.45};
    b.focal_scale = {0.61, 0.64};
    b.camera_height = {1.75, 1.9};
    ensure_world(worlds / "camera_a", a, 21, s.frames);
    ensure_world(worlds / "camera_b", b, 22, std::max(20, s.frames / 4));
    const Split d{load(worlds / "camera_a", "trainval"), load(worlds / "camera_b", "trainval")};
    rep.add("camera", "Trained on camera A, evaluated on camera B (r4d's own)",
            {run<Zhu>("Zhu", d, s, {}), run<R4D>("R4D", d, s, {.sigma = s.sigma})});
}

// r4d's own: an uncertainty head (LaplaceHead) on image R4D and on geometry-only R4D. Each trains
// on four fifths of the training frames; its spread is calibrated (one factor, 90 % intervals)
// on the last fifth, which it never trained on; it is reported on the validation split as it is,
// with every reference removed, on a night world and on a camera the world never had (longer
// lens, higher mount), and per distance. Chart: calibration.svg (expected against observed
// coverage).
void table_uncertainty(const Split& d, const Scale& all, Report& rep, const fs::path& out) {
    const Scale s = all.in("uncertainty");
    const auto held = static_cast<std::ptrdiff_t>(d.train.size() / 5);
    const std::vector<Frame> fit(d.train.begin(), d.train.end() - held), calibration(d.train.end() - held, d.train.end());
    std::vector<std::pair<std::string, std::vector<Frame>>> conditions{{"validation", d.val}, {"no references", d.val}};
    for (Frame& f : conditions[1].second) f.references.clear();
    const fs::path night = out / "worlds" / "night", camera = out / "worlds" / "camera_new";
    ensure_world(night, world_settings(s, sim::Lighting::night), 12, std::max(20, s.frames / 4));
    sim::WorldSettings new_camera = world_settings(s, sim::Lighting::mixed);
    new_camera.focal_scale = {0.70, 0.74};  // the world's cameras: 0.52-0.64
    new_camera.camera_height = {2.1, 2.3};  // the world's: 1.3-1.9 m
    ensure_world(camera, new_camera, 23, std::max(20, s.frames / 4));
    conditions.emplace_back("night", load(night, "trainval"));
    conditions.emplace_back("new camera", load(camera, "trainval"));

    std::vector<Row> rows;
    std::vector<IntervalLine> lines, by_distance;
    std::vector<figures::CoverageSeries> series;
    const auto add = [&]<class Est>(const std::string& name) {
        train::TrainReport report;
        auto est = train_model<Est>(name, fit, s, {.sigma = s.sigma}, 1, report);
        const double factor = eval::calibrate_spread(*est, std::span<const Frame>(calibration));
        std::fprintf(stderr, "uncertainty: %s: spread calibrated on %zu frames: x %.3f\n", name.c_str(),
                     calibration.size(), factor);
        for (const auto& [condition, frames] : conditions) {
            Row r{name + ", " + condition, eval::evaluate(*est, frames, 8, world_bins), report.seconds};
            r.extra["spread_factor"] = factor;
            const auto& e = r.ev;
            std::vector<double> raw;
            for (double v : e.spreads) raw.push_back(v / factor);
            auto l = interval_lines(name, condition, e.predictions, e.ground_truths, e.spreads, raw, factor);
            lines.insert(lines.end(), l.begin(), l.end());
            if (condition == "validation") {
                auto b = interval_lines(name, "", e.predictions, e.ground_truths, e.spreads, raw, factor, world_bins);
                by_distance.insert(by_distance.end(), b.begin(), b.end());
                series.push_back({name, e.intervals->curve});
            }
            rows.push_back(std::move(r));
        }
    };
    add.template operator()<models::ImageR4DLaplace>("R4D + LaplaceHead");
    add.template operator()<models::GeometryR4DLaplace>("R4D, geometry only + LaplaceHead");
    figures::calibration_chart(series, out / "calibration.svg");
    rep.add("uncertainty", "Uncertainty head: the metrics per condition", rows);
    rep.fields["intervals"] = interval_lines_json(lines);
    rep.fields["intervals_by_distance"] = interval_lines_json(by_distance);
    const std::string md = interval_markdown("Uncertainty head: intervals per condition (calibration chart: calibration.svg)", lines) +
                           interval_markdown("Uncertainty head: intervals per true distance (validation split)", by_distance);
    rep.markdown += md;
    std::cout << md << std::flush;
    rep.write();
}

void check_sanity(const Report& rep) {
    // What CI asserts of a quick run: every metric finite and in range, and R4D not worse than Zhu.
    std::map<std::string, double> abs_rel;
    for (auto& [key, list] : rep.tables.items())
        for (const auto& m : list) {
            for (const char* k : {"lt5", "lt10", "lt15"})
                require(m[k].get<double>() >= 0 && m[k].get<double>() <= 1, "r4d-reproduce", m["name"].get<std::string>(),
                        ": ", k, " outside [0, 1]");
            for (const char* k : {"abs_rel", "sq_rel", "rmse", "rmse_log"})
                require(std::isfinite(m[k].get<double>()) && m[k].get<double>() >= 0, "r4d-reproduce",
                        m["name"].get<std::string>(), ": ", k, " not finite");
            if (key == "main") abs_rel[m["name"].get<std::string>()] = m["abs_rel"].get<double>();
        }
    if (abs_rel.count("R4D") && abs_rel.count("Zhu"))
        require(abs_rel["R4D"] <= abs_rel["Zhu"], "r4d-reproduce", "sanity: R4D (Abs Rel ", abs_rel["R4D"],
                ") is worse than Zhu (", abs_rel["Zhu"], ")");
}

// ---- commands -------------------------------------------------------------------------------
struct Args {
    std::string command;
    std::map<std::string, std::string> values;
    bool quick = false;   // --quick, the same as --scale quick
    bool resume = false;  // continue the training states of an interrupted run in --out

    std::string get(const std::string& flag, std::optional<std::string> fallback = std::nullopt) const {
        if (auto it = values.find(flag); it != values.end()) return it->second;
        if (fallback) return *fallback;
        throw UsageError{command + " needs " + flag};
    }
    // A flag's number, or `fallback` when the flag is absent.
    double number(const std::string& flag, double fallback) const {
        if (!values.count(flag)) return fallback;
        const std::string& text = values.at(flag);
        std::size_t used = 0;
        double v = 0;
        try {
            v = std::stod(text, &used);
        } catch (const std::exception&) {
        }
        if (used == 0 || used != text.size()) throw UsageError{flag + " needs a number, got '" + text + "'"};
        return v;
    }
    // The run's scale and, under --out, its training states: kept from an interrupted run with
    // --resume, otherwise cleared first (a fresh run never reads an older run's models).
    Scale scale(const fs::path& out, const std::string& fallback = "standard") const {
        Scale s = scale_named(quick ? "quick" : get("--scale", fallback));
        s.states = out / "state";
        s.reference_dropout = number("--reference-dropout", s.reference_dropout);
        if (!(s.reference_dropout >= 0 && s.reference_dropout < 1))
            throw UsageError{r4d::detail::concat("--reference-dropout must lie in [0, 1), got ", s.reference_dropout)};
        if (!resume) fs::remove_all(s.states);
        return s;
    }
};

Args parse(int argc, char** argv) {
    if (argc < 2) throw UsageError{"missing command"};
    Args a{argv[1], {}};
    if (a.command == "--help" || a.command == "-h") return a;
    if (a.command != "demo" && a.command != "sim" && a.command != "kitti")
        throw UsageError{"unknown command '" + a.command + "'"};
    for (int i = 2; i < argc; ++i) {
        const std::string f = argv[i];
        if (f == "--quick") {
            a.quick = true;
        } else if (f == "--resume") {
            a.resume = true;
        } else if (f == "--out" || f == "--root" || f == "--table" || f == "--train-split" || f == "--eval-split" ||
                   f == "--box-noise" || f == "--baseline-training" || f == "--svr" || f == "--methods" ||
                   f == "--folds" || f == "--scale" || f == "--reference-dropout") {
            if (i + 1 >= argc) throw UsageError{f + " needs a value"};
            a.values[f] = argv[++i];
        } else {
            throw UsageError{"unknown argument '" + f + "'"};
        }
    }
    return a;
}

int demo(const Args& a) {
    const fs::path out = a.get("--out", "out/demo");
    Scale s = a.scale(out).in("demo");
    if (s.name == "full") throw UsageError{"the demo has no full scale: r4d-reproduce sim --scale full"};
    if (!s.quick()) s.epochs = 30, s.frames = 1000;
    const fs::path world = out / "world";
    ensure_world(world, world_settings(s, sim::Lighting::mixed), 4, s.frames);
    const Split d = load_world(world);
    std::fprintf(stderr, "demo: %zu train frames (%zu targets), %zu val frames (%zu targets)\n", d.train.size(),
                 baselines::count_targets(d.train), d.val.size(), baselines::count_targets(d.val));
    Report rep{out};
    // Zhu trains on a second thread beside R4D: each model is single-threaded and deterministic
    // on its own, so the numbers are those of one after the other, in about half the time.
    auto zhu = std::async(std::launch::async, [&] { return run<Zhu>("Zhu", d, s, {}); });
    train::TrainReport report;
    auto r4d = train_model<R4D>("R4D", d.train, s, {.sigma = s.sigma}, 1, report);
    std::vector<Row> rows{run_baseline("DisNet", baselines::DisNet{}, d), zhu.get()};
    rows.push_back(evaluate_row("R4D", *r4d, d, {}, report.seconds));
    best_and_worst_picture(*r4d, d.val, out / "attention.png");
    rep.add("demo", "Demo: DisNet, Zhu & Fang and R4D on a small synthetic world", rows);
    check_sanity(rep);
    std::cout << "wrote " << (out / "results.md").string() << ", " << (out / "attention.png").string() << "\n";
    return 0;
}

int sim_tables(const Args& a) {
    const fs::path out = a.get("--out");
    const Scale s = a.scale(out);
    // The full scale writes its own world unless --root names one.
    fs::path root;
    if (s.name == "full" && !a.values.count("--root")) {
        root = out / "world";
        ensure_world(root, world_settings(s, sim::Lighting::mixed), 6, s.frames);
    } else {
        root = a.get("--root");
    }
    // One table, a comma-separated list of tables, or all.
    const std::string table = a.get("--table");
    static const std::vector<std::string> names{"main", "sources", "learning", "embeddings", "relative", "refs",
                                                "ood", "sigma", "camera", "per-range", "attention", "dropout",
                                                "uncertainty"};
    std::vector<std::string> chosen;
    for (std::size_t b = 0; b <= table.size();) {
        const std::size_t e = std::min(table.find(',', b), table.size());
        const std::string t = table.substr(b, e - b);
        if (t != "all" && std::find(names.begin(), names.end(), t) == names.end())
            throw UsageError{"unknown table '" + t + "'"};
        chosen.push_back(t);
        b = e + 1;
    }
    const auto wants = [&](const char* t) {
        return std::find(chosen.begin(), chosen.end(), "all") != chosen.end() ||
               std::find(chosen.begin(), chosen.end(), t) != chosen.end();
    };
    Report rep{out};
    rep.fields["scale"] = {{"name", s.name}, {"epochs", s.epochs}, {"world", root.string()}};
    // --box-noise: detector-like boxes, every target and reference box of both splits jittered
    // once (core/box_noise.hpp), as in the KITTI run.
    const double box_noise = a.number("--box-noise", 0);
    check_box_noise_fraction(box_noise);
    rep.fields["box_noise"] = box_noise;
    std::optional<Split> d;
    const auto data = [&]() -> const Split& {
        if (!d) {
            d = load_world(root);
            apply_box_noise(d->train, box_noise, 0xb0c5ULL);
            apply_box_noise(d->val, box_noise, 0xe7a1ULL);
        }
        return *d;
    };
    const auto t0 = std::chrono::steady_clock::now();
    if (wants("main")) table_main(data(), s, rep, out, !wants("attention"));
    if (wants("sources")) table_sources(data(), s, rep);
    if (wants("learning")) table_learning(data(), s, rep);
    if (wants("embeddings")) table_embeddings(data(), s, rep);
    if (wants("relative")) table_relative(data(), s, rep);
    if (wants("refs")) table_refs(data(), s, rep);
    if (wants("sigma")) table_sigma(data(), s, rep);
    if (wants("dropout")) table_dropout(data(), s, rep);
    if (wants("per-range")) table_per_range(data(), s, rep, out);
    if (wants("attention")) table_attention(data(), s, rep, out);
    if (wants("ood")) table_ood(out / "worlds", s, rep);
    if (wants("camera")) table_camera(out / "worlds", s, rep);
    if (wants("uncertainty")) table_uncertainty(data(), s, rep, out);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rep.markdown += "Run time: " + std::to_string(int(seconds)) + " s\n";
    rep.write();
    check_sanity(rep);
    return 0;
}

// The kitti command's summary: each method's mean +- standard deviation over the folds.
std::string kitti_summary_markdown(const baselines::KittiGeometryReport& r) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os << "### Real KITTI labels, pseudo long-range, geometry only: mean +- sd over " << r.folds.size()
       << " fold(s)\n\n| method | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    for (const auto& m : r.summary) {
        const auto pm = [&](double mean, double sd, double scale, int digits) {
            os.precision(digits);
            os << scale * mean << " +- " << scale * sd << " | ";
        };
        os << "| " << m.name << " | ";
        pm(m.mean.lt5, m.spread.lt5, 100, 1);
        pm(m.mean.lt10, m.spread.lt10, 100, 1);
        pm(m.mean.lt15, m.spread.lt15, 100, 1);
        pm(m.mean.abs_rel, m.spread.abs_rel, 100, 1);
        pm(m.mean.sq_rel, m.spread.sq_rel, 1, 2);
        pm(m.mean.rmse, m.spread.rmse, 1, 2);
        pm(m.mean.rmse_log, m.spread.rmse_log, 1, 3);
        os << "\n";
    }
    os << "\n(shares and Abs Rel in %)\n\n";
    return os.str();
}

int kitti_table(const Args& a) {
    const fs::path out = a.get("--out");
    baselines::KittiGeometryOptions opt;
    opt.root = a.get("--root");
    if (a.values.count("--train-split") || a.values.count("--eval-split")) {
        if (a.values.count("--folds")) throw UsageError{"--folds or --train-split/--eval-split, not both"};
        opt.folds.clear();
        opt.train_split = a.get("--train-split");
        opt.eval_split = a.get("--eval-split");
    } else {
        // The fold files of a folder, fold_0.txt, fold_1.txt, ... (as r4d-kitti splits writes them).
        const fs::path dir = a.get("--folds", "tools/kitti_splits");
        opt.folds.clear();
        for (int k = 0; fs::is_regular_file(dir / ("fold_" + std::to_string(k) + ".txt")); ++k)
            opt.folds.push_back((dir / ("fold_" + std::to_string(k) + ".txt")).string());
        if (opt.folds.size() < 2)
            throw UsageError{"--folds: '" + dir.string() + "' holds fewer than two fold_K.txt files"};
    }
    opt.quick = a.quick || a.get("--scale", "standard") == "quick";
    opt.log = [](const std::string& line) { std::fprintf(stderr, "kitti: %s\n", line.c_str()); };
    opt.box_noise = a.number("--box-noise", 0);
    if (const std::string v = a.get("--baseline-training", "long-range"); v == "all-distances")
        opt.baseline_training = baselines::BaselineTraining::all_distances;
    else if (v != "long-range")
        throw UsageError{"--baseline-training is long-range or all-distances, got '" + v + "'"};
    if (const std::string v = a.get("--svr", "tuned"); v == "libsvm-defaults")
        opt.svr_setup = baselines::SvrSetup::libsvm_defaults;
    else if (v != "tuned")
        throw UsageError{"--svr is tuned or libsvm-defaults, got '" + v + "'"};
    if (const auto it = a.values.find("--methods"); it != a.values.end()) {
        opt.methods.clear();
        std::stringstream list(it->second);
        for (std::string m; std::getline(list, m, ',');) opt.methods.push_back(m);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const auto result = baselines::compare_kitti_geometry(opt);
    Report rep{out};
    rep.fields["box_noise"] = baselines::box_noise_json(result);
    json summary = json::array();
    for (const auto& m : result.summary) {
        json mean, sd;
        baselines::to_json(mean, baselines::MethodResult{m.name, m.mean, {}, m.mean.count, 0, 0});
        baselines::to_json(sd, baselines::MethodResult{m.name, m.spread, {}, 0, 0, 0});
        summary.push_back({{"name", m.name}, {"folds", m.folds}, {"mean", mean}, {"sd", sd}});
    }
    rep.fields["summary"] = summary;
    json memoriser = json::array();
    for (std::size_t k = 0; k < result.folds.size(); ++k) {
        const auto& fold = result.folds[k];
        // How detector-like the boxes were: KITTI counts a car detection correct from IoU 0.7.
        const auto& ov = fold.eval_overlap;
        char line[512];
        std::snprintf(line, sizeof line,
                      "Eval split %s: %zu train frames (%zu targets), %zu eval frames (%zu targets); leak check: a "
                      "1-nearest-neighbour memoriser scores %.1f %% < 10 %%; box noise %g of the box side: eval "
                      "target boxes at mean IoU %.3f with their labels, %.1f %% at IoU >= %g",
                      fold.eval_split.c_str(), fold.train_frames, fold.train_targets, fold.eval_frames,
                      fold.eval_targets, 100 * fold.memoriser_lt10, result.box_noise, ov.mean_iou,
                      100 * ov.share_at_threshold, ov.threshold);
        std::fprintf(stderr, "kitti: %s\n", line);
        rep.markdown += std::string(line) + ".\n\n";
        memoriser.push_back({{"eval_split", fold.eval_split}, {"memoriser_lt10", fold.memoriser_lt10}});
        std::vector<Row> rows;
        std::string chosen;
        for (const auto& m : fold.methods) {
            Row r{m.name, {}, m.train_seconds};
            r.ev.metrics = m.metrics;
            r.ev.by_distance = m.by_distance;
            r.ev.seconds_per_target = m.seconds_per_target;
            r.extra["setting"] = m.setting;
            r.extra["selection"] = json::object();
            for (const auto& [label, abs_rel] : m.selection) r.extra["selection"][label] = abs_rel;
            chosen += (chosen.empty() ? "" : "; ") + m.name + ": " + m.setting;
            rows.push_back(std::move(r));
        }
        rep.markdown += "Chosen on the inner validation fold: " + chosen + ".\n\n";
        rep.add(result.folds.size() == 1 ? "kitti" : "kitti_fold_" + std::to_string(k),
                "Real KITTI labels, pseudo long-range, geometry only: evaluated on " + fold.eval_split, rows);
    }
    rep.fields["leak_check"] = memoriser;
    std::string table = kitti_summary_markdown(result);
    // The uncertainty head's intervals, pooled over the folds (every fold's targets once, each
    // predicted by the model that did not train on it, its spread calibrated on that model's
    // inner validation fold). KITTI has one camera and daylight only: no night or camera rows.
    std::vector<IntervalLine> lines, by_distance;
    // One pool of per-target results (the uncalibrated spread: divided by its fold's factor).
    struct Pool {
        std::vector<double> predictions, truths, spreads, raw;
        void add(const eval::Evaluation& e, double factor) {
            predictions.insert(predictions.end(), e.predictions.begin(), e.predictions.end());
            truths.insert(truths.end(), e.ground_truths.begin(), e.ground_truths.end());
            spreads.insert(spreads.end(), e.spreads.begin(), e.spreads.end());
            for (double v : e.spreads) raw.push_back(v / factor);
        }
    };
    for (std::size_t m = 0; m < opt.methods.size(); ++m) {
        Pool with, without;
        double factor = 0;
        int folds = 0;
        for (const auto& fold : result.folds) {
            const auto& r = fold.methods[m];
            if (!r.with_spread) continue;
            factor += r.spread_factor, ++folds;
            with.add(*r.with_spread, r.spread_factor);
            without.add(*r.without_references, r.spread_factor);
        }
        if (folds == 0) continue;
        const std::string& name = opt.methods[m];
        factor /= folds;  // shown: the folds' mean factor
        const auto add = [&](std::vector<IntervalLine>& to, const std::string& condition, const Pool& p,
                             const std::vector<double>& bins = {}) {
            const auto l = interval_lines(name, condition, p.predictions, p.truths, p.spreads, p.raw, factor, bins);
            to.insert(to.end(), l.begin(), l.end());
        };
        add(lines, "pseudo long-range targets", with);
        add(lines, "no references", without);
        add(by_distance, "", with, eval::default_bin_edges());
    }
    if (!lines.empty()) {
        rep.fields["intervals"] = interval_lines_json(lines);
        rep.fields["intervals_by_distance"] = interval_lines_json(by_distance);
        table += interval_markdown("Uncertainty head on KITTI: intervals pooled over the folds", lines) +
                 interval_markdown("Uncertainty head on KITTI: intervals per true distance, pooled over the folds", by_distance);
        std::vector<figures::CoverageSeries> series;
        series.push_back({lines.front().model, lines.front().calibrated.curve});
        figures::calibration_chart(series, out / "calibration.svg");
    }
    std::cout << table;
    rep.markdown += table;
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rep.markdown += "Run time: " + std::to_string(int(seconds)) + " s\n";
    rep.write();
    check_sanity(rep);
    return 0;
}

}  // namespace

#ifndef R4D_TOOL_NO_MAIN  // fuzz/tool_args.cpp includes the tool for its parser
int main(int argc, char** argv) {
    return tool::run("r4d-reproduce", usage, [&] {
        const Args a = parse(argc, argv);
        if (a.command == "--help" || a.command == "-h") {
            std::cout << usage;
            return 0;
        }
        tool::require_output_folder(a.get("--out", a.command == "demo" ? "out/demo" : std::optional<std::string>{}));
        if (a.command == "demo") return demo(a);
        if (a.command == "sim") return sim_tables(a);
        return kitti_table(a);
    });
}
#endif

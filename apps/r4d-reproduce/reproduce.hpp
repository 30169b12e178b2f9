#pragma once
// What the jobs of r4d-reproduce share: the run's scale, the worlds, the results (rows, the report,
// interval lines), the training runs and the model compositions. The jobs: demo.cpp, sim_tables.cpp
// (the synthetic world's tables), kitti.cpp (real KITTI labels); main.cpp reads the arguments.
#include <r4d/baselines/disnet.hpp>
#include <r4d/baselines/temporal.hpp>
#include <r4d/data/sequence_frames.hpp>
#include <r4d/experiments/kitti_protocol.hpp>
#include <r4d/baselines/svr.hpp>
#include <r4d/data/frames.hpp>
#include <r4d/estimator.hpp>
#include <r4d/eval/table.hpp>
#include <r4d/models/recipes.hpp>
#include <r4d/sim/dataset.hpp>
#include <r4d/stream/sequence.hpp>
#include <r4d/train/trainer.hpp>

#include "common/args.hpp"
#include "common/engine.hpp"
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
#include <set>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace fs = std::filesystem;
using namespace r4d;
using nlohmann::json;

namespace reproduce {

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
    nn::Precision precision = nn::Precision::fp32;  // the CNN trunks' training (--precision)
    nn::Engine engine = nn::fastest_exact_engine(); // and its code (--engine)
    std::uint64_t seed = 1;   // the main table's training seed (--seed)
    fs::path states;          // one training state per model (resumable); empty: none
    std::string table;        // the table being run (shown in the progress line)

    bool quick() const { return name == "quick"; }
    Scale in(const std::string& t) const {
        Scale s = *this;
        s.table = t;
        return s;
    }
};

Scale scale_named(const std::string& name);

// ---- data -----------------------------------------------------------------------------------
struct Split {
    std::vector<Frame> train, val;
};

sim::WorldSettings world_settings(const Scale& s, sim::Lighting lighting);
// Writes a world unless one with the same settings and seed is there already.
void ensure_world(const fs::path& root, const sim::WorldSettings& settings, std::uint64_t seed, int frames);
std::vector<Frame> load(const fs::path& root, const std::string& split);
// Loads both splits and says how many of their frames with targets have no reference.
Split load_world(const fs::path& root);

// ---- results --------------------------------------------------------------------------------
struct Row {
    std::string name;
    eval::Evaluation ev;
    double train_seconds = 0;
    json extra = json::object();
};

json row_json(const Row& r);
std::string markdown_table(const std::string& title, const std::vector<Row>& rows);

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
inline const std::vector<double> world_bins{0, 40, 60, 80, 100, 150, std::numeric_limits<double>::infinity()};

// ---- intervals (the uncertainty head) ---------------------------------------------------------
// One line of an interval table: a model's intervals on one condition (or distance bin), as
// reported (calibrated), before the calibration, and the fixed-percentage baseline's on the
// same predictions (k fitted where the calibration was).
struct IntervalLine {
    std::string model, condition;
    double abs_rel = 0;
    eval::IntervalMetrics calibrated, raw, baseline;
};

std::string bin_label(double lo, double hi);

// The per-target results of one model, pooled (over folds, where each has its own calibration).
struct IntervalPool {
    std::vector<double> predictions, truths;
    std::vector<Spread> spreads, raw;              // as reported; raw: before the calibration
    std::vector<eval::FixedPercentage> baselines;  // per target
    void add(const eval::Evaluation& e, std::span<const Spread> raw_spreads, const eval::FixedPercentage& baseline);
};

// `condition` over all of the pool's targets, or with `bins` one line per distance bin.
std::vector<IntervalLine> interval_lines(const std::string& model, const std::string& condition, const IntervalPool& pool,
                                         const std::vector<double>& bins = {});
json interval_lines_json(const std::vector<IntervalLine>& lines);
std::string interval_markdown(const std::string& title, const std::vector<IntervalLine>& lines);

// ---- training runs --------------------------------------------------------------------------
// `trunk`: the model has a CNN trunk (the first such says once what trunks run on).
train::TrainerOptions trainer_options(const Scale& s, const std::string& label, std::optional<double> sigma, bool trunk);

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
    std::unique_ptr<Est> est = models::make_unique<Est>(eo, o.in_channels);
    est->set_weight_precision(nn::Precision::fp32, s.engine);  // --engine: the trunks infer on it too
    train::TrainerOptions t = trainer_options(s, name, o.sigma, requires { est->backbone().engine(); });
    t.seed = models::trainer_seed(seed);  // the batch order and augmentation draws follow the seed too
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
    auto est = train_model<Est>(name, data.train, s, o, s.seed, report);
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

// What CI asserts of a quick run (every metric finite and in range, R4D not worse than Zhu).
void check_sanity(const Report& rep);
// The end of a command: its run time since `start` in results.md, the files written, the sanity check.
void finish(Report& rep, std::chrono::steady_clock::time_point start);

// ---- commands -------------------------------------------------------------------------------
// The parsed arguments of one job (args.hpp declares them).
using Args = tool::args::Parsed;

// The run's scale and, under --out, its training states: kept from an interrupted run with
// --resume, otherwise cleared first (a fresh run never reads an older run's models).
Scale scale(const Args& a, const fs::path& out, const std::string& fallback = "standard");

// The jobs.
int demo(const Args& a);
int sim_tables(const Args& a);
int kitti_table(const Args& a);

}  // namespace reproduce

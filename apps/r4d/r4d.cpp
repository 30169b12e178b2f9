// r4d: train, predict and evaluate on one's own KITTI-format data.
//
//   r4d models
//   r4d train --root DIR --split S [--val-split S] --model NAME --out FILE [options]
//   r4d predict --model FILE|NAME --root DIR --split S --out DIR [--draw DIR] [--targets DIR]
//   r4d evaluate --model FILE|NAME --root DIR --split S [--out DIR] [--targets DIR]
//
// A root is any KITTI object-format folder (label_2, calib, ImageSets; image_2 where the model
// needs images; the synthetic world's lidar/radar/map sidecars where present, docs/data.md).
// Targets are the label objects of the pseudo long-range rule (Car, Van, Truck at z >= the
// cutoff), or a detector's boxes (--targets), references come from the LiDAR labels (or the lidar/ detections) nearer than the
// cutoff, and from radar/ and map/ with --radar and --map. The model file records the model's
// name and these data options, so predict and evaluate read a root as training did.
//
// Exit status: 0 done, 1 bad data or a failure, 2 a usage error (examples/tool.hpp).
#include <r4d/data/frames.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/io/safetensors.hpp>
#include <r4d/models.hpp>
#include <r4d/train/trainer.hpp>

#include <nlohmann/json.hpp>

#include "common/figures.hpp"
#include "common/tool.hpp"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#ifndef R4D_SOURCE_MODELS_DIR
#define R4D_SOURCE_MODELS_DIR ""
#endif

namespace fs = std::filesystem;
using namespace r4d;
using json = nlohmann::ordered_json;
using tool::UsageError;

namespace {

constexpr const char* usage =
    "usage: r4d models\n"
    "       r4d train --root DIR --split S [--val-split S] --model NAME --out FILE\n"
    "                 [--epochs N] [--sigma METRES] [--seed N] [--cutoff METRES] [--radar] [--map] [--resume]\n"
    "                 [--calibration-split S]\n"
    "       r4d predict --model FILE|NAME --root DIR --split S --out DIR [--draw DIR] [--targets DIR]\n"
    "                   [--no-sample-check] [--precision fp32|bf16]\n"
    "       r4d evaluate --model FILE|NAME --root DIR --split S [--out DIR] [--targets DIR] [--no-sample-check]\n"
    "                    [--precision fp32|bf16]\n"
    "\n"
    "  models    the compositions train knows, what each needs, and the bundled trained models\n"
    "  train     trains NAME with its recipe (models.hpp) on the split's pseudo long-range targets and\n"
    "            writes FILE (safetensors); the training state is written after every epoch to\n"
    "            FILE.state, and --resume continues an interrupted run from it (without --resume an\n"
    "            old state is discarded); --val-split reports validation metrics after every epoch;\n"
    "            --calibration-split (models with an uncertainty head, *-laplace): after training, scales\n"
    "            the spread so that 90 % intervals cover 90 % of that split's targets (frames the model\n"
    "            did not train on, and not those you report)\n"
    "  predict   writes DIR/<id>.txt (KITTI label lines of the targets, the predicted distance as the\n"
    "            location's z) and DIR/<id>.json (references used, fusion weights; with an uncertainty\n"
    "            head the spread and the 80 % and 90 % intervals) per frame, and with ground truth\n"
    "            DIR/metrics.json and metrics.md; --draw writes attention pictures\n"
    "  evaluate  prints the seven metrics and per-range bins (with an uncertainty head also the\n"
    "            intervals' coverage and width); --out writes metrics.json and metrics.md\n"
    "  --no-sample-check  loads the model without re-running its parity sample (a check that the\n"
    "            file's weights compute what they computed when saved; it costs one small prediction)\n"
    "  --precision  bf16: the model's trunk and ROI FCs run in bf16 (oneDNN; AVX512_BF16 or AMX), where\n"
    "            this build and CPU can (else a note, and fp32); fp32 (default): r4d's reference code\n"
    "  --model   a file, or the name of a bundled model (r4d models lists them)\n"
    "  --cutoff  the pseudo long-range rule: targets at z >= METRES, LiDAR references nearer (40)\n"
    "  --targets a detector's boxes as the targets: DIR/<id>.txt in KITTI format; those of Car, Van, Truck\n"
    "            that no reference covers (IoU >= 0.5); ground truth from the label target each overlaps\n";

// ---- arguments --------------------------------------------------------------------------------
struct Args {
    std::string command;
    std::map<std::string, std::string> values;
    std::set<std::string> flags;

    std::string get(const std::string& name) const {
        const auto it = values.find(name);
        if (it == values.end()) throw UsageError{command + " needs " + name};
        return it->second;
    }
    std::optional<std::string> find(const std::string& name) const {
        const auto it = values.find(name);
        return it == values.end() ? std::nullopt : std::optional<std::string>(it->second);
    }
    double number(const std::string& name, double fallback, double lo, double hi) const {
        const auto v = find(name);
        if (!v) return fallback;
        double x = 0;
        const auto [end, ec] = std::from_chars(v->data(), v->data() + v->size(), x);
        if (ec != std::errc{} || end != v->data() + v->size() || !(x >= lo && x <= hi))
            throw UsageError{name + " needs a number in [" + json(lo).dump() + ", " + json(hi).dump() + "], got '" + *v + "'"};
        return x;
    }
};

Args parse(int argc, char** argv) {
    if (argc < 2) throw UsageError{"missing command"};
    Args a{argv[1], {}, {}};
    static const std::map<std::string, std::set<std::string>> allowed{
        {"models", {}},
        {"train", {"--root", "--split", "--val-split", "--model", "--out", "--epochs", "--sigma", "--seed", "--cutoff",
                   "--radar", "--map", "--resume", "--calibration-split"}},
        {"predict", {"--model", "--root", "--split", "--out", "--draw", "--targets", "--no-sample-check", "--precision"}},
        {"evaluate", {"--model", "--root", "--split", "--out", "--targets", "--no-sample-check", "--precision"}},
        {"--help", {}},
        {"-h", {}}};
    const auto cmd = allowed.find(a.command);
    if (cmd == allowed.end()) throw UsageError{"unknown command '" + a.command + "'"};
    const std::set<std::string> booleans{"--radar", "--map", "--resume", "--no-sample-check"};
    for (int i = 2; i < argc; ++i) {
        const std::string f = argv[i];
        if (!cmd->second.count(f)) throw UsageError{"unknown argument '" + f + "' for " + a.command};
        if (booleans.count(f)) {
            a.flags.insert(f);
            continue;
        }
        if (i + 1 >= argc) throw UsageError{f + " needs a value"};
        if (!a.values.emplace(f, argv[++i]).second) throw UsageError{f + " given twice"};
    }
    return a;
}

// ---- what a model file records ---------------------------------------------------------------
// How a root is read for a model: the same at training, prediction and evaluation.
struct DataOptions {
    double cutoff = 40;
    bool radar = false, map = false;
};

json to_json(const DataOptions& d) { return {{"cutoff", d.cutoff}, {"radar", d.radar}, {"map", d.map}}; }

DataOptions data_options_from(const std::string& text, const std::string& where) {
    const json j = json::parse(text);
    DataOptions d{j.at("cutoff").get<double>(), j.at("radar").get<bool>(), j.at("map").get<bool>()};
    require(std::isfinite(d.cutoff) && d.cutoff > 0, where, "r4d.data: cutoff must be positive, got ", d.cutoff);
    return d;
}

data::FrameOptions frame_options(const models::ModelInfo& m, const DataOptions& d, bool keep_empty) {
    data::FrameOptions fo;
    fo.cutoff(d.cutoff);
    if (!m.references) fo.lidar.reset();
    if (m.references && d.radar) fo.radar = RadarOptions{};
    if (m.references && d.map) fo.map = MapOptions{};
    fo.load_images = m.images;
    fo.keep_frames_without_targets = keep_empty;
    return fo;
}

// The bundled models: the installed share/r4d/models beside the executable, then the source tree's.
std::vector<fs::path> model_folders() {
    std::vector<fs::path> dirs;
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) dirs.push_back(exe.parent_path().parent_path() / "share" / "r4d" / "models");
    if (*R4D_SOURCE_MODELS_DIR) dirs.emplace_back(R4D_SOURCE_MODELS_DIR);
    return dirs;
}

std::vector<std::pair<std::string, fs::path>> bundled_models() {
    std::vector<std::pair<std::string, fs::path>> out;
    std::set<std::string> seen;
    for (const fs::path& dir : model_folders()) {
        std::error_code ec;
        if (!fs::is_directory(dir, ec)) continue;
        std::vector<fs::path> files;
        for (const auto& e : fs::directory_iterator(dir, ec))
            if (e.path().extension() == ".safetensors") files.push_back(e.path());
        std::sort(files.begin(), files.end());
        for (const fs::path& f : files)
            if (seen.insert(f.stem().string()).second) out.emplace_back(f.stem().string(), f);
    }
    return out;
}

fs::path resolve_model(const std::string& arg) {
    std::error_code ec;
    if (fs::exists(arg, ec)) return arg;
    std::string names;
    for (const auto& [name, path] : bundled_models()) {
        if (name == arg) return path;
        names += (names.empty() ? "" : ", ") + name;
    }
    throw Error("--model " + arg, "not found: no such file, and no bundled model of that name (bundled: " +
                                      (names.empty() ? std::string("none found") : names) + ")");
}

struct ModelFile {
    fs::path path;
    std::string name;  // the catalogue name
    DataOptions data;
    std::map<std::string, std::string> metadata;
};

ModelFile read_model_file(const std::string& arg) {
    ModelFile m;
    m.path = resolve_model(arg);
    m.metadata = io::read_safetensors(m.path).metadata;
    const std::string where = m.path.string();
    const auto name = m.metadata.find("r4d.model");
    require(name != m.metadata.end(), where, "no r4d.model metadata: not written by `r4d train`");
    require(models::find_model(name->second) != nullptr, where, "unknown model '", name->second, "'");
    m.name = name->second;
    const auto data = m.metadata.find("r4d.data");
    require(data != m.metadata.end(), where, "no r4d.data metadata: not written by `r4d train`");
    try {
        m.data = data_options_from(data->second, where);
    } catch (const json::exception& e) {
        throw Error(where, std::string("bad r4d.data metadata: ") + e.what());
    }
    return m;
}

// ---- output ----------------------------------------------------------------------------------
const std::vector<double> range_bins{0, 40, 50, 60, 70, 80, 100, 150, std::numeric_limits<double>::infinity()};

std::string percent(double share) {
    char s[32];
    std::snprintf(s, sizeof s, "%.1f", 100 * share);
    return s;
}

std::string metrics_markdown(const std::string& title, const eval::Evaluation& e) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    const eval::Metrics& m = e.metrics;
    os << "### " << title << "\n\n| targets | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    os.precision(2);
    os << "| " << m.count << " | " << percent(m.lt5) << " | " << percent(m.lt10) << " | " << percent(m.lt15) << " | "
       << percent(m.abs_rel) << " | " << m.sq_rel << " | " << m.rmse << " | ";
    os.precision(3);
    os << m.rmse_log << " |\n\nBy true distance:\n\n| metres | targets | <10% | Abs Rel |\n|---|---|---|---|\n";
    for (const eval::DistanceBin& b : e.by_distance) {
        os << "| " << json(b.lo).dump() << (std::isinf(b.hi) ? std::string("+") : "-" + json(b.hi).dump()) << " | ";
        if (b.metrics) os << b.metrics->count << " | " << percent(b.metrics->lt10) << " | " << percent(b.metrics->abs_rel) << " |\n";
        else os << "0 | | |\n";
    }
    if (e.intervals) {
        const eval::IntervalMetrics& iv = *e.intervals;
        os << "\nIntervals (uncertainty head): 80 % interval covers " << percent(iv.coverage80)
           << " % of the targets (mean width " << percent(iv.width80) << " % of the distance), 90 % covers "
           << percent(iv.coverage90) << " % (width " << percent(iv.width90) << " %)\n";
    }
    os << "\n(shares and Abs Rel in %)\n";
    return os.str();
}

void write_metrics(const fs::path& dir, const std::string& title, const eval::Evaluation& e, const ModelFile& m) {
    json j = json::parse(eval::metrics_json(e.metrics, e.by_distance).dump());
    if (e.intervals) j["intervals"] = json::parse(eval::interval_json(*e.intervals).dump());
    j["model"] = m.name;
    j["model_file"] = m.path.filename().string();
    io::write_text_atomically(dir / "metrics.json", j.dump(2) + "\n");
    io::write_text_atomically(dir / "metrics.md", metrics_markdown(title, e));
}

// The point at depth z on the ray through the box's centre (what a KITTI location holds, here
// for the object's centre rather than its bottom).
Eigen::Vector3d point_at_depth(const Camera& c, const Box2D& b, double z) {
    const Projection& P = c.P();
    const double w = z + P(2, 3);
    return {(b.center_x() * w - P(0, 2) * z - P(0, 3)) / P(0, 0), (b.center_y() * w - P(1, 2) * z - P(1, 3)) / P(1, 1), z};
}

// ---- inputs -----------------------------------------------------------------------------------
// A split's frames and, per target, the input line it came from (written back with the
// predicted location).
struct Inputs {
    std::vector<Frame> frames;
    std::vector<std::vector<Object3D>> lines;
};

// Targets are the labels' (the pseudo long-range rule), or with `detections` a detector's boxes:
// <detections>/<id>.txt in KITTI format, each of a target class that no reference box already
// covers (IoU >= 0.5: LiDAR sees it), its ground truth the distance of the label target it
// overlaps (IoU >= 0.5), when one does.
Inputs load_inputs(const fs::path& root, const std::string& split, const models::ModelInfo& info, const DataOptions& d,
                   bool keep_empty, const std::optional<fs::path>& detections) {
    Inputs in;
    in.frames = data::load_frames(root, split, frame_options(info, d, keep_empty || detections));
    const kitti::Dataset dataset(root, split);
    data::PseudoLongRangeRule rule;
    rule.cutoff = d.cutoff;
    const auto is_target_class = [&](const std::string& type) {
        return std::find(rule.target_classes.begin(), rule.target_classes.end(), type) != rule.target_classes.end();
    };
    for (Frame& f : in.frames) {
        std::vector<Object3D> lines;
        if (!detections) {
            for (const Object3D& o : kitti::read_labels(dataset.label_path(f.id)))
                if (rule.is_target(o)) lines.push_back(o);
            require(lines.size() == f.targets.size(), dataset.label_path(f.id).string(), "expected ",
                    f.targets.size(), " target lines, found ", lines.size());
        } else {
            std::vector<Target> targets;
            for (const Object3D& o : kitti::read_detections(*detections / (f.id + ".txt"))) {
                const Box2D box = o.box.clipped(f.width, f.height);
                if (!is_target_class(o.type) || box.empty()) continue;
                if (std::any_of(f.references.begin(), f.references.end(),
                                [&](const Reference& r) { return iou(r.box, box) >= 0.5; }))
                    continue;
                Target t{box, o.type, std::nullopt};
                double best = 0.5;
                for (const Target& label : f.targets)
                    if (const double v = iou(label.box, box); v >= best) best = v, t.distance = label.distance;
                targets.push_back(std::move(t));
                lines.push_back(o);
            }
            f.targets = std::move(targets);
        }
        in.lines.push_back(std::move(lines));
    }
    return in;
}

// ---- commands ---------------------------------------------------------------------------------
int list_models() {
    std::cout << "Compositions (r4d train --model NAME):\n";
    for (const models::ModelInfo& m : models::catalogue)
        std::printf("  %-12s needs %s\n  %-12s %s\n", std::string(m.name).c_str(), std::string(m.needs).c_str(), "",
                    std::string(m.description).c_str());
    std::cout << "Bundled trained models (--model NAME):\n";
    const auto bundled = bundled_models();
    if (bundled.empty()) std::cout << "  none found\n";
    for (const auto& [name, path] : bundled) std::printf("  %-20s %s\n", name.c_str(), path.string().c_str());
    return 0;
}

template <class Est>
int train_command(const Args& a, const models::ModelInfo& info) {
    const fs::path root = a.get("--root"), out = a.get("--out");
    const std::string split = a.get("--split");
    const DataOptions d{a.number("--cutoff", 40, 1, 1000), a.flags.count("--radar") > 0, a.flags.count("--map") > 0};
    train::TrainerOptions t = models::default_recipe(info);
    t.epochs = static_cast<int>(a.number("--epochs", t.epochs, 1, 100000));
    if (a.find("--sigma")) {  // distance augmentation, metres; 0: none
        const double sigma = a.number("--sigma", 0, 0, 10000);
        t.augmentation.reset();
        if (sigma > 0) t.augmentation = train::Augmentation{sigma};
    }
    const auto seed = static_cast<std::uint64_t>(a.number("--seed", 1, 0, 1e9));
    t.seed = 6 + seed;
    t.label = std::string(info.name);
    // The output must be writable before hours of training.
    const fs::path dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
    tool::require_output_folder(dir, "--out's folder");
    t.resume = out.string() + ".state";
    if (!a.flags.count("--resume")) fs::remove(t.resume);

    const auto fo = frame_options(info, d, false);
    const std::vector<Frame> frames = data::load_frames(root, split, fo);
    std::size_t targets = 0;
    for (const Frame& f : frames) targets += f.targets.size();
    require(targets > 0, root.string(), "split '", split, "' has no target under the pseudo long-range rule (cutoff ",
            d.cutoff, " m)");
    std::vector<Frame> val;
    if (const auto v = a.find("--val-split")) val = data::load_frames(root, *v, fo);
    std::fprintf(stderr, "r4d train: %s on %zu frames (%zu targets) of %s, split %s, %d epochs\n", t.label.c_str(),
                 frames.size(), targets, root.string().c_str(), split.c_str(), t.epochs);

    std::vector<Frame> calibration;
    if (const auto c = a.find("--calibration-split")) {
        require(info.spread, "--calibration-split", "model '", info.name,
                "' has no uncertainty head (the *-laplace models have one)");
        calibration = data::load_frames(root, *c, fo);
        require(!calibration.empty(), root.string(), "calibration split '", *c, "' has no target");
    }

    Est est = models::make<Est>({.seed = seed});
    const train::TrainReport report = train::Trainer<Est>(t).fit(est, frames, val);
    double spread_factor = 1;
    if (!calibration.empty()) {
        spread_factor = eval::calibrate_spread(est, std::span<const Frame>(calibration));
        std::fprintf(stderr, "r4d train: spread calibrated on %zu frames: x %.3f\n", calibration.size(), spread_factor);
    }
    const json provenance = {{"root", root.lexically_normal().string()},
                             {"split", split},
                             {"frames", frames.size()},
                             {"targets", targets},
                             {"frames_digest", [&] {
                                  std::vector<const Frame*> p;
                                  for (const Frame& f : frames) p.push_back(&f);
                                  return train::frames_digest(p);
                              }()},
                             {"epochs", t.epochs},
                             {"sigma", t.augmentation ? t.augmentation->sigma : 0.0},
                             {"seed", seed},
                             {"spread_calibration", spread_factor},
                             {"train_seconds", report.seconds}};
    est.save(out, {{"r4d.model", std::string(info.name)}, {"r4d.data", to_json(d).dump()},
                   {"r4d.trained_on", provenance.dump()}});
    fs::remove(t.resume);  // the finished model replaces its training state
    json summary = {{"model", info.name}, {"out", out.string()}, {"train_seconds", report.seconds}};
    if (!report.epochs.empty() && report.epochs.back().val)
        summary["val"] = json::parse(eval::metrics_json(*report.epochs.back().val).dump());
    std::cout << summary.dump() << "\n";
    return 0;
}

template <class Est>
int predict_or_evaluate(const Args& a, const ModelFile& m, bool predict) {
    const models::ModelInfo& info = *models::find_model(m.name);
    const fs::path root = a.get("--root");
    const std::string split = a.get("--split");
    std::optional<fs::path> out, draw, detections;
    if (predict) out = a.get("--out");
    if (const auto v = a.find("--out")) out = *v;
    if (const auto v = a.find("--draw")) draw = *v;
    if (const auto v = a.find("--targets")) detections = *v;
    if (out) tool::require_output_folder(*out);
    if (draw) tool::require_output_folder(*draw, "--draw");

    Est est = models::make<Est>();
    const auto loaded = est.load(m.path, a.flags.count("--no-sample-check") ? Est::SampleCheck::off : Est::SampleCheck::on);
    if (!loaded.note.empty()) std::fprintf(stderr, "r4d: note: %s\n", loaded.note.c_str());
    if (const auto p = a.find("--precision")) {
        if (*p != "fp32" && *p != "bf16") throw tool::UsageError{"--precision is fp32 or bf16, got '" + *p + "'"};
        if (*p == "bf16" && est.set_weight_precision(nn::Precision::bf16) != nn::Precision::bf16)
            std::fprintf(stderr, "r4d: note: --precision bf16: this model has no part that runs in bf16 here (a trunk "
                                 "or ROI FCs, with oneDNN in the build and AVX512_BF16 in the CPU); running fp32\n");
    }
    Inputs in = load_inputs(root, split, info, m.data, predict, detections);
    const std::string title = std::string(info.name) + " (" + m.path.filename().string() + ") on " + root.string() +
                              " / " + split + (detections ? ", targets from " + detections->string() : "");

    if (predict) {
        std::size_t targets = 0;
        for (std::size_t i = 0; i < in.frames.size(); ++i) {
            const Frame& f = in.frames[i];
            const std::vector<TargetPrediction> pred = est.predict(f);
            std::vector<Object3D>& lines = in.lines[i];
            json targets_json = json::array();
            for (std::size_t t = 0; t < pred.size(); ++t, ++targets) {
                const TargetPrediction& p = pred[t];
                lines[t].location = point_at_depth(f.camera, f.targets[t].box, p.distance);
                json refs = json::array();
                for (std::size_t k = 0; k < p.references.size(); ++k) {
                    const Reference& r = f.references[static_cast<std::size_t>(p.references[k])];
                    json e = {{"index", p.references[k]},
                              {"box", {r.box.x1(), r.box.y1(), r.box.x2(), r.box.y2()}},
                              {"distance", r.distance},
                              {"kind", to_string(r.kind)},
                              {"type", r.type},
                              {"confidence", r.confidence},
                              {"weight", p.weights[k]}};
                    if (k < p.relative.size()) e["relative"] = p.relative[k];
                    refs.push_back(std::move(e));
                }
                const Target& target = f.targets[t];
                json tj = {{"index", t},
                           {"type", target.type},
                           {"box", {target.box.x1(), target.box.y1(), target.box.x2(), target.box.y2()}},
                           {"distance", p.distance},
                           {"true_distance", target.distance ? json(*target.distance) : json(nullptr)}};
                if (p.spread > 0) {
                    const Interval i80 = p.interval(0.8), i90 = p.interval(0.9);
                    tj["spread"] = p.spread;
                    tj["interval80"] = {i80.low, i80.high};
                    tj["interval90"] = {i90.low, i90.high};
                }
                tj["references"] = std::move(refs);
                targets_json.push_back(std::move(tj));
            }
            kitti::write_labels(*out / (f.id + ".txt"), lines);
            io::write_text_atomically(*out / (f.id + ".json"),
                                      json{{"id", f.id}, {"model", m.name}, {"targets", std::move(targets_json)}}.dump(2) + "\n");
            if (draw && !pred.empty()) figures::attention_picture(f, pred, *draw / (f.id + ".png"));
        }
        std::fprintf(stderr, "r4d predict: %zu frames, %zu targets -> %s\n", in.frames.size(), targets,
                     out->string().c_str());
    }
    // The metrics over the targets with ground truth (every label target; the detections that
    // overlap one).
    std::size_t unknown = 0;
    for (Frame& f : in.frames) {
        const auto n = f.targets.size();
        std::erase_if(f.targets, [](const Target& t) { return !t.distance; });
        unknown += n - f.targets.size();
    }
    std::size_t known = 0;
    for (const Frame& f : in.frames) known += f.targets.size();
    if (known == 0) {
        std::cout << "no metrics: no target with a ground-truth distance\n";
        require(predict, root.string(), "evaluate needs targets with ground-truth distances in split '", split, "'");
        return 0;
    }
    const eval::Evaluation e = eval::evaluate(est, in.frames, 8, range_bins);
    std::cout << metrics_markdown(title, e) << std::flush;
    if (unknown > 0) std::cout << unknown << " target(s) without ground truth are not in the metrics\n";
    if (out) write_metrics(*out, title, e, m);
    return 0;
}

int main_body(int argc, char** argv) {
    const Args a = parse(argc, argv);
    if (a.command == "--help" || a.command == "-h") {
        std::cout << usage;
        return 0;
    }
    if (a.command == "models") return list_models();
    if (a.command == "train") {
        const std::string name = a.get("--model");
        int status = 2;
        if (!models::with_model(name, [&](const models::ModelInfo& info, auto* tag) {
                status = train_command<std::remove_pointer_t<decltype(tag)>>(a, info);
            }))
            throw UsageError{"unknown model '" + name + "' (r4d models lists them)"};
        return status;
    }
    const ModelFile m = read_model_file(a.get("--model"));
    int status = 1;
    models::with_model(m.name, [&](const models::ModelInfo&, auto* tag) {
        status = predict_or_evaluate<std::remove_pointer_t<decltype(tag)>>(a, m, a.command == "predict");
    });
    return status;
}

}  // namespace

#ifndef R4D_TOOL_NO_MAIN
int main(int argc, char** argv) {
    return tool::run("r4d", usage, [&] { return main_body(argc, argv); });
}
#endif

// r4d: train, predict and evaluate on one's own KITTI-format data.
//
//   r4d models
//   r4d train --root DIR --split S [--val-split S] --model NAME --out FILE [options]
//   r4d predict --model FILE|NAME --root DIR --split S --out DIR [--draw DIR] [--targets DIR]
//   r4d evaluate --model FILE|NAME --root DIR --split S [--out DIR] [--targets DIR]
//
// A root is any KITTI object-format folder (label_2, calib, ImageSets; image_2 where the model
// needs images; the synthetic world's lidar/radar/map sidecars where present, docs/data.md), or a
// KITTI tracking folder (label_02, calib, oxts, lidar/ with the LiDAR detections of tracks) for
// the geometry models: geometry-temporal reads only these, with the track's past as references.
// Targets are the label objects of the pseudo long-range rule (Car, Van, Truck at z >= the
// cutoff), or a detector's boxes (--targets), references come from the LiDAR labels (or the lidar/ detections) nearer than the
// cutoff, and from radar/ and map/ with --radar and --map. The model file records the model's
// name and these data options, so predict and evaluate read a root as training did.
//
// Exit status: 0 done, 1 bad data or a failure, 2 a usage error (common/tool.hpp); the arguments: args.hpp.
#include <r4d/data/detections.hpp>
#include <r4d/data/frames.hpp>
#include <r4d/data/sequence_frames.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/eval/table.hpp>
#include <r4d/io/safetensors.hpp>
#include <r4d/models/predictor.hpp>
#include <r4d/models/train_root.hpp>

#include <nlohmann/json.hpp>

#include "args.hpp"
#include "common/engine.hpp"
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

// ---- arguments --------------------------------------------------------------------------------
// Declared in args.hpp; parse() has checked every value's type and range.
using Args = tool::args::Parsed;

// ---- model files (r4d/models/model_file.hpp) ---------------------------------------------------
using models::DataOptions;
using models::frame_options;
using models::ModelFile;

// The folders searched for bundled models after models::model_folders' (R4D_MODELS_DIR, the
// installed share/r4d/models): the source tree's, when this r4d runs from a build tree.
std::vector<fs::path> source_model_folders() {
    if (*R4D_SOURCE_MODELS_DIR) return {fs::path(R4D_SOURCE_MODELS_DIR)};
    return {};
}

// ---- output ----------------------------------------------------------------------------------
void write_metrics(const fs::path& dir, const std::string& title, const eval::Evaluation& e, const ModelFile& m) {
    json j = e;  // the metrics schema (docs/data.md, "Metrics files")
    j["model"] = m.name;
    j["model_file"] = m.path.filename().string();
    io::write_text_atomically(dir / "metrics.json", j.dump(2) + "\n");
    io::write_text_atomically(dir / "metrics.md", eval::markdown_evaluation(title, e));
}

// ---- inputs -----------------------------------------------------------------------------------
// A split's frames and, per target, the input line it came from (written back with the
// predicted location).
struct Inputs {
    std::vector<Frame> frames;
    std::vector<std::vector<Object3D>> lines;
    // A tracking root's: per frame its target lines with frame and track id (written back per
    // sequence), and the sequence ids in the split's order.
    std::vector<std::vector<kitti::TrackedObject>> tracked;
    std::vector<std::string> sequences;
};

// A temporal model reads tracking roots only: a usage error before any work.
void require_root_for(const models::ModelInfo& info, const fs::path& root, const Args& a) {
    if (info.temporal && !data::is_tracking_root(root))
        throw a.error("model '" + std::string(info.name) + "' reads a tracking root (label_02/, calib/, oxts/, lidar/: docs/data.md); " +
                      root.string() + " has no label_02/");
}

// A tracking root's frames for `info` (models::load_root_frames: streamed by `model` where it
// takes its own estimates), and per frame its target lines with frame and track id.
Inputs load_tracking_inputs(const fs::path& root, const std::string& split, const models::ModelInfo& info,
                            const DataOptions& d, const models::Predictor* model) {
    Inputs in;
    const std::vector<data::Sequence> drives = models::read_tracking_drives(root, split, info);
    in.frames = models::load_sequence_frames(std::span<const data::Sequence>(drives), info, d, model);
    const data::SequenceFrameOptions o = models::sequence_options(info, d);
    std::map<std::string, const data::Sequence*> by_id;
    for (const data::Sequence& q : drives) by_id[q.id] = &q, in.sequences.push_back(q.id);
    for (const Frame& f : in.frames) {
        const auto slash = f.id.rfind('/');
        const data::Sequence& q = *by_id.at(f.id.substr(0, slash));
        const std::size_t index = std::stoul(f.id.substr(slash + 1));
        std::vector<kitti::TrackedObject> lines;
        for (const kitti::TrackedObject& t : q.frames.at(index).labels)
            if (o.rule.is_target(t.object)) lines.push_back(t);
        require(lines.size() == f.targets.size(), (root / "label_02" / (q.id + ".txt")).string(), "frame ", index,
                ": expected ", f.targets.size(), " target lines, found ", lines.size());
        std::vector<Object3D> objects;
        for (const kitti::TrackedObject& t : lines) objects.push_back(t.object);
        in.lines.push_back(std::move(objects));
        in.tracked.push_back(std::move(lines));
    }
    return in;
}

// Targets are the labels' (the pseudo long-range rule), or with `detections` a detector's boxes:
// <detections>/<id>.txt in KITTI format, matched as data::match_detections does (a target class,
// no reference covering it, the ground truth of the label target it overlaps).
Inputs load_inputs(const fs::path& root, const std::string& split, const models::ModelInfo& info, const DataOptions& d,
                   bool keep_empty, const std::optional<fs::path>& detections) {
    Inputs in;
    in.frames = data::load_frames(root, split, frame_options(info, d, keep_empty || detections));
    const kitti::Dataset dataset(root, split);
    data::PseudoLongRangeRule rule;
    rule.cutoff = d.cutoff;
    for (Frame& f : in.frames) {
        std::vector<Object3D> lines;
        if (!detections) {
            for (const Object3D& o : kitti::read_labels(dataset.label_path(f.id)))
                if (rule.is_target(o)) lines.push_back(o);
            require(lines.size() == f.targets.size(), dataset.label_path(f.id).string(), "expected ",
                    f.targets.size(), " target lines, found ", lines.size());
        } else {
            const std::vector<Object3D> boxes = kitti::read_detections(*detections / (f.id + ".txt"));
            data::DetectionTargets matched = data::match_detections(f, boxes, {.target_classes = rule.target_classes});
            for (const std::size_t i : matched.detections) lines.push_back(boxes[i]);
            f.targets = std::move(matched.targets);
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
    const auto bundled = models::bundled_models(source_model_folders());
    if (bundled.empty()) std::cout << "  none found\n";
    for (const auto& [name, path] : bundled) std::printf("  %-20s %s\n", name.c_str(), path.string().c_str());
    return 0;
}

int train_command(const Args& a) {
    const std::string name = a.get("--model");
    const models::ModelInfo* info = models::find_model(name);
    if (!info) throw a.error("unknown model '" + name + "' (r4d models lists them)");
    models::RootTraining r{.root = a.get("--root"), .split = a.get("--split"), .model = name, .out = a.get("--out")};
    r.data = {a.number("--cutoff", 40), a.on("--radar"), a.on("--map")};
    if (a.find("--estimates") && !info->temporal)
        throw a.error("--estimates belongs to the temporal models (geometry-temporal), not '" + name + "'");
    if (info->temporal) r.data.history = TrackHistoryOptions{.estimates = a.integer<int>("--estimates", TrackHistoryOptions{}.estimates)};
    if (a.find("--epochs")) r.epochs = a.integer<int>("--epochs", 0);
    if (a.find("--sigma")) r.sigma = a.number("--sigma", 0);
    r.seed = a.integer<std::uint64_t>("--seed", 1);
    if (const auto v = a.find("--val-split")) r.val_split = *v;
    if (const auto c = a.find("--calibration-split")) r.calibration_split = *c;
    r.resume = a.on("--resume");
    for (const char* flag : {"--engine", "--precision"})
        if (a.find(flag) && !info->images)
            throw a.error(std::string(flag) + " chooses how a trunk trains; '" + name + "' has none (an image model has)");
    r.engine = tool::engine_flag(a);
    r.precision = tool::training_precision_flag(a, *r.engine);
    require_root_for(*info, r.root, a);
    // The output is proven before hours of training: a file name in a writable folder, apart from
    // the root's data; the trainer takes FILE.state's lock at once (another live run on this
    // --out stops there) and holds it until the model file is written.
    tool::require_output_file(r.out, "--out", {".state", ".state.lock"}, a.help);
    tool::require_apart(r.out, "--out", tool::root_inputs(r.root), a.help);
    std::cout << models::train_root(r).dump() << "\n";
    return 0;
}

int predict_or_evaluate(const Args& a, bool predict) {
    const fs::path root = a.get("--root");
    const std::string split = a.get("--split");
    std::optional<fs::path> out, draw, detections;
    if (predict) out = a.get("--out");
    if (const auto v = a.find("--out")) out = *v;
    if (const auto v = a.find("--draw")) draw = *v;
    if (const auto v = a.find("--targets")) detections = *v;
    // Outputs are proven before loading, and apart from what the command reads: the root's data,
    // the detections and the model file.
    const std::string model = a.get("--model");
    std::vector<fs::path> inputs = tool::root_inputs(root);
    if (detections) inputs.push_back(*detections);
    if (fs::exists(model)) inputs.push_back(model);
    for (const auto& [dir, flag] : {std::pair{out, "--out"}, std::pair{draw, "--draw"}})
        if (dir) {
            tool::require_apart(*dir, flag, inputs, a.help);
            tool::require_output_folder(*dir, flag, a.help);
        }

    const auto precision = a.find("--precision");  // fp32 or bf16: the parser checks

    const nn::Engine engine = tool::engine_flag(a);
    models::OpenOptions open_options{.engine = engine, .folders = source_model_folders(), .where = "--model " + model};
    if (a.on("--no-sample-check")) open_options.sample_check = models::SampleCheck::off;
    models::Predictor predictor = models::open(model, open_options);
    const ModelFile& m = predictor.file();
    const models::ModelInfo& info = predictor.info();
    if (!predictor.load_note().empty()) std::fprintf(stderr, "r4d: note: %s\n", predictor.load_note().c_str());
    if (precision) {
        if (*precision == "bf16" && predictor.set_precision(nn::Precision::bf16, engine) != nn::Precision::bf16)
            std::fprintf(stderr, "r4d: note: --precision bf16: this model has no part that runs in bf16 here (a trunk "
                                 "or ROI FCs, with oneDNN in the build and AVX512_BF16 in the CPU); running fp32\n");
    }
    const bool tracking = data::is_tracking_root(root);
    if (tracking && detections) throw a.error("--targets reads an object root's frames; " + root.string() + " is a tracking root");
    require_root_for(info, root, a);
    Inputs in = tracking ? load_tracking_inputs(root, split, info, m.data, &predictor)
                         : load_inputs(root, split, info, m.data, predict, detections);
    if (info.images)  // once the inputs are read: a refusal stays the first line on stderr
        std::fprintf(stderr, "r4d: the trunk infers on %s (%s)\n", nn::to_string(predictor.engine()),
                     predictor.precision() == nn::Precision::bf16 ? "bf16" : "fp32");
    const std::string title = std::string(info.name) + " (" + m.path.filename().string() + ") on " + root.string() +
                              " / " + split + (detections ? ", targets from " + detections->string() : "");

    if (predict) {
        std::size_t targets = 0;
        std::map<std::string, std::vector<kitti::TrackedObject>> sequence_lines;  // a tracking root's, per sequence
        for (const std::string& q : in.sequences) sequence_lines[q];
        for (std::size_t i = 0; i < in.frames.size(); ++i) {
            const Frame& f = in.frames[i];
            const std::vector<TargetPrediction> pred = predictor.predict(f);
            std::vector<Object3D>& lines = in.lines[i];
            json targets_json = json::array();
            for (std::size_t t = 0; t < pred.size(); ++t, ++targets) {
                const TargetPrediction& p = pred[t];
                lines[t].location = f.camera.point_at_depth({f.targets[t].box.center_x(), f.targets[t].box.center_y()}, p.distance);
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
                    if (r.past)  // an earlier observation of the target's track
                        e["past"] = {{"track", r.past->track}, {"age", r.past->age}, {"ego_advance", r.past->ego_advance},
                                     {"measured", r.past->measured}, {"spread", r.past->spread}};
                    refs.push_back(std::move(e));
                }
                const Target& target = f.targets[t];
                json tj = {{"index", t},
                           {"type", target.type},
                           {"track", target.track},
                           {"box", {target.box.x1(), target.box.y1(), target.box.x2(), target.box.y2()}},
                           {"distance", p.distance},
                           {"true_distance", target.distance ? json(*target.distance) : json(nullptr)}};
                if (p.spread.known()) {
                    const Interval i80 = p.interval(0.8), i90 = p.interval(0.9);
                    tj["spread"] = p.spread.mean();
                    tj["spread_below"] = p.spread.below;
                    tj["spread_above"] = p.spread.above;
                    tj["interval80"] = {i80.low, i80.high};
                    tj["interval90"] = {i90.low, i90.high};
                }
                tj["references"] = std::move(refs);
                targets_json.push_back(std::move(tj));
            }
            if (tracking) {  // <seq>/<frame>: the frame's files in a folder per sequence
                const std::string q = f.id.substr(0, f.id.rfind('/'));
                for (std::size_t t = 0; t < lines.size(); ++t) {
                    in.tracked[i][t].object.location = lines[t].location;
                    sequence_lines[q].push_back(in.tracked[i][t]);
                }
                for (const auto& dir : {out, draw})
                    if (dir) fs::create_directories(*dir / q);
            } else {
                kitti::write_labels(*out / (f.id + ".txt"), lines);
            }
            io::write_text_atomically(*out / (f.id + ".json"),
                                      json{{"id", f.id}, {"model", m.name}, {"targets", std::move(targets_json)}}.dump(2) + "\n");
            if (draw && !pred.empty()) figures::frame_picture(f, pred, *draw / (f.id + ".png"));
        }
        for (const auto& [q, lines] : sequence_lines) kitti::write_tracking_labels(*out / (q + ".txt"), lines);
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
    const eval::Evaluation e = eval::evaluate(predictor, in.frames, 8, eval::range_bin_edges());
    std::cout << eval::markdown_evaluation(title, e) << std::flush;
    if (unknown > 0) std::cout << unknown << " target(s) without ground truth are not in the metrics\n";
    if (out) {
        write_metrics(*out, title, e, m);
        figures::evaluation_charts(e, *out);
    }
    return 0;
}

int main_body(int argc, char** argv) {
    const Args a = tool::args::parse(r4d_cli::arguments(), argc, argv);
    if (a.reply) {
        std::cout << *a.reply;
        return 0;
    }
    if (a.command == "models") return list_models();
    if (a.command == "train") return train_command(a);
    return predict_or_evaluate(a, a.command == "predict");
}

}  // namespace

int main(int argc, char** argv) {
    return tool::run("r4d", [&] { return main_body(argc, argv); });
}

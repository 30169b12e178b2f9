#pragma once
// models::train_root: a named composition (models.hpp) trained with its recipe (recipes.hpp) on a
// split of a KITTI object or tracking root, and saved as a model file with the data options and
// where it was trained (model_file.hpp). What `r4d train` runs, and the Python module's r4d.train.
//
//   r4d::models::train_root({.root = "data/kitti_sample", .split = "sample", .model = "geometry",
//                            .out = "model.safetensors"});
//
// The training state is written to <out>.state after every epoch (its lock held from the start:
// a second run on the same out is refused) and removed once the model file is written; `resume`
// continues an interrupted run from it.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "r4d/eval/evaluate.hpp"
#include "r4d/models/predictor.hpp"
#include "r4d/models/recipes.hpp"
#include "r4d/stream/sequence.hpp"

namespace r4d::models {

struct RootTraining {
    std::filesystem::path root;
    std::string split;
    std::string model;                      // a catalogue name ("geometry", "geometry-temporal", ...)
    std::filesystem::path out;              // the model file
    DataOptions data{};                     // how the root is read; history: a temporal model's
    std::optional<int> epochs{};            // the recipe's by default
    std::optional<double> sigma{};          // distance augmentation, metres (0: none); the recipe's by default
    std::uint64_t seed = 1;                 // the parameters' (the trainer's: trainer_seed)
    std::optional<std::string> val_split{}; // validation after every epoch; the file keeps the best epoch
    std::optional<std::string> calibration_split{};  // *-laplace: the spread calibrated on it afterwards
    bool resume = false;                    // continue from <out>.state
    std::optional<nn::Engine> engine{};     // a trunk's training code; TrainerOptions' default (the fastest exact)
    nn::Precision precision = nn::Precision::fp32;  // a trunk's training products (bf16: oneDNN, mixed precision)
    train::TrainerOptions::Progress progress = train::TrainerOptions::Progress::automatic;
};

// Below this many targets a calibration factor is noted as rough (its 90 % quantile rests on a few).
inline constexpr std::size_t min_calibration_targets = 30;

template <class Est>
nlohmann::ordered_json train_root_as(const ModelInfo& info, const RootTraining& r) {
    using json = nlohmann::ordered_json;
    const std::string where = "train " + std::string(info.name);
    require(!r.data.history || info.temporal, where, "a track history belongs to the temporal models (geometry-temporal)");
    DataOptions d = r.data;
    if (info.temporal && !d.history) d.history = TrackHistoryOptions{};
    if (d.history) d.history->validate();
    train::TrainerOptions t = default_recipe(info);
    if (r.epochs) t.epochs = *r.epochs;
    if (r.sigma) {
        require(std::isfinite(*r.sigma) && *r.sigma >= 0, where, "sigma must be >= 0 metres, got ", *r.sigma);
        t.augmentation.reset();
        if (*r.sigma > 0) t.augmentation = train::Augmentation{*r.sigma};
    }
    t.seed = trainer_seed(r.seed);
    if (r.engine) t.engine = *r.engine;
    t.precision = r.precision;
    t.label = std::string(info.name);
    t.progress = r.progress;
    t.resume = r.out.string() + ".state";
    t.restart = !r.resume;
    t.keep_best = r.val_split.has_value();  // the model file gets the best epoch on it
    train::Trainer<Est> trainer(t);         // takes <out>.state's lock now, before the data loads

    const auto load = [&](const std::string& s) { return load_root_frames<Predictor>(r.root, s, info, d); };
    std::vector<Frame> frames;
    if (info.temporal && d.history->estimates > 0) {
        // With its own estimates: it trains on the drives as streamed by models that did not train
        // on them (stream/sequence.hpp, streamed_training_frames), two more runs of the recipe.
        const std::vector<data::Sequence> drives = read_tracking_drives(r.root, r.split, info);
        int half = 0;
        frames = streamed_training_frames(drives, sequence_options(info, d), {.history = *d.history, .own_estimates = true},
                                          [&](std::vector<Frame> fit) {
                                              train::TrainerOptions h = t;
                                              h.resume.clear(), h.keep_best = false;
                                              h.label = t.label + " (streams half " + std::to_string(half++) + ")";
                                              auto m = make_unique<Est>({.seed = r.seed});
                                              train::Trainer<Est>(h).fit(*m, fit, {});
                                              return m;
                                          });
    } else {
        frames = load(r.split);
    }
    std::size_t targets = 0;
    for (const Frame& f : frames) targets += f.targets.size();
    require(targets > 0, r.root.string(), "split '", r.split, "' has no target under the pseudo long-range rule (cutoff ",
            d.cutoff, " m)");
    std::vector<Frame> val;
    if (r.val_split) {
        val = load(*r.val_split);
        require(!val.empty(), r.root.string(), "validation split '", *r.val_split, "' has no target");
    }
    std::vector<Frame> calibration;
    if (r.calibration_split) {
        const std::string& c = *r.calibration_split;
        require(info.spread, "calibration split " + c, "model '", info.name, "' has no uncertainty head (the *-laplace models have one)");
        calibration = load(c);
        require(!calibration.empty(), r.root.string(), "calibration split '", c, "' has no target");
        // Calibrating on frames the model trained on would scale its spread to its training error.
        // (A frame of both splits has the same targets in both, so it is among `frames`.)
        std::set<std::string> trained_ids;
        for (const Frame& f : frames) trained_ids.insert(f.id);
        for (const Frame& f : calibration)
            require(!trained_ids.contains(f.id), "calibration split " + c, "frame ", f.id, " is in the training split '",
                    r.split, "': calibrate on frames the model does not train on");
        std::size_t n = 0;
        for (const Frame& f : calibration) n += f.targets.size();
        if (n < min_calibration_targets)
            std::fprintf(stderr, "r4d train: note: calibration split '%s' has %zu targets (under %zu): its factor is a rough one\n",
                         c.c_str(), n, min_calibration_targets);
    }
    std::fprintf(stderr, "r4d train: %s on %zu frames (%zu targets) of %s, split %s, %d epochs\n", t.label.c_str(),
                 frames.size(), targets, r.root.string().c_str(), r.split.c_str(), t.epochs);
    if constexpr (requires(Est& e) { e.backbone().set_training_engine(t.engine); })
        std::fprintf(stderr, "r4d train: the trunk's convolutions train on %s and infer on %s (fp32)\n",
                     nn::training_description(t.engine, t.precision).c_str(), nn::to_string(t.engine));

    Est est = make<Est>({.seed = r.seed});
    est.set_weight_precision(nn::Precision::fp32, t.engine);  // validation and calibration run on it too
    const train::TrainReport report = trainer.fit(est, frames, val);
    SpreadCalibration spread_calibration;
    if (!calibration.empty()) {
        // A model that streams its own estimates is calibrated on the drives as it streams them:
        // its spread then includes what its estimates carry forward.
        if (info.temporal && d.history->estimates > 0) {
            const std::vector<data::Sequence> drives = read_tracking_drives(r.root, *r.calibration_split, info);
            calibration = run_stream(est, std::span<const data::Sequence>(drives), sequence_options(info, d),
                                     {.history = *d.history, .own_estimates = true});
        }
        spread_calibration = eval::calibrate_spread(est, std::span<const Frame>(calibration));
        std::fprintf(stderr, "r4d train: spread calibrated on %zu frames: %s\n", calibration.size(),
                     eval::describe(spread_calibration).c_str());
    }
    std::vector<const Frame*> pointers;
    for (const Frame& f : frames) pointers.push_back(&f);
    const json provenance = {{"root", r.root.lexically_normal().string()},
                             {"split", r.split},
                             {"frames", frames.size()},
                             {"targets", targets},
                             {"frames_digest", train::frames_digest(pointers)},
                             {"epochs", t.epochs},
                             {"sigma", t.augmentation ? t.augmentation->sigma : 0.0},
                             {"seed", r.seed},
                             {"spread_calibration", json(spread_calibration)},
                             {"train_seconds", report.seconds}};
    save(est, r.out, {.data = d, .trained_on = provenance.dump()});
    std::filesystem::remove(t.resume);  // the finished model replaces its training state
    json summary = {{"model", info.name}, {"out", r.out.string()}, {"train_seconds", report.seconds}};
    if (t.keep_best && report.best_epoch > 0) {  // the saved weights are the best epoch's on the validation split
        std::fprintf(stderr, "r4d train: saved epoch %d of %zu, the best on the validation split (Abs Rel %.4f)\n",
                     report.best_epoch, report.epochs.size(), report.best_abs_rel);
        summary["best_epoch"] = report.best_epoch;
        summary["val"] = *report.epochs[static_cast<std::size_t>(report.best_epoch - 1)].val;
    }
    return summary;
}

// Trains r.model (a catalogue name) as train_root_as does; returns the summary `r4d train` prints:
// {"model", "out", "train_seconds"} and, with a validation split, "best_epoch" and "val".
inline nlohmann::ordered_json train_root(const RootTraining& r) {
    nlohmann::ordered_json summary;
    if (!with_model(r.model, [&](const ModelInfo& info, auto* tag) {
            summary = train_root_as<std::remove_pointer_t<decltype(tag)>>(info, r);
        }))
        throw Error("train", "unknown model '" + r.model + "' (r4d models lists them)");
    return summary;
}

}  // namespace r4d::models

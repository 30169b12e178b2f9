#pragma once
// models::open(path): a model file (or a bundled model's name) as a ready predictor of the
// right composition, without naming its type:
//
//   const r4d::models::Predictor p = r4d::models::open("my.safetensors");
//   auto frames = r4d::data::load_frames(root, split, p.frame_options());  // read as training did
//   for (const r4d::Frame& f : frames) auto out = p.predict(f);            // const, thread-safe
//   auto e = r4d::eval::evaluate(p, frames);                               // p is a predictor
//   auto seen = p.load_frames(root, split);  // an object or a tracking root, read for p (streamed
//                                            // where p takes its own earlier estimates)
//
// The handle is cheap to copy (copies share one estimator); predict is const and may run on
// several threads at once (Estimator::predict). set_precision converts the weights: not while
// another thread predicts.
#include <filesystem>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "r4d/data/sequences.hpp"
#include "r4d/models/model_file.hpp"
#include "r4d/stream/sequence.hpp"

namespace r4d::models {

enum class SampleCheck { on, off };  // Estimator::load's check of the file's parity sample

struct OpenOptions {
    SampleCheck sample_check = SampleCheck::on;
    nn::Precision precision = nn::Precision::fp32;  // bf16 where the build and CPU can (set_precision)
    nn::Engine engine = nn::fastest_exact_engine();  // fp32: a trunk on oneDNN, or r4d's own code
    std::vector<std::filesystem::path> folders{};   // bundled-model folders after the usual ones
    std::string where{};                            // names the model in a not-found error
};

// The frames of split `split` of `root` read for model `m` with data options `d`: an object
// root's (data::load_frames with frame_options), or a tracking root's (a root with label_02/:
// sequence_options, every frame with targets of the split's drives). A temporal model that takes
// its own earlier estimates gets each drive as `streamer` streams it (r4d::run_stream: the
// estimates are among the references); without a streamer, and for any other model, a tracking
// root gives the batch path's frames (for a temporal model the track's LiDAR past, which a
// stream without estimates equals). `keep_frames_without_targets` applies to object roots.
// load_sequence_frames is the tracking half, on drives read by read_tracking_drives (which refuses
// a root without label_02/ and a split without a drive).
inline std::vector<data::Sequence> read_tracking_drives(const std::filesystem::path& root, const std::string& split,
                                                        const ModelInfo& m) {
    require(data::is_tracking_root(root), root.string(), "model '", m.name, "' reads a tracking root (label_02/, calib/, "
            "oxts/, lidar/: docs/data.md); this one has no label_02/");
    std::vector<data::Sequence> drives = data::read_sequences(root, split);
    require(!drives.empty(), root.string(), "split '", split, "' names no sequence");
    return drives;
}

template <class Model>
std::vector<Frame> load_sequence_frames(std::span<const data::Sequence> drives, const ModelInfo& m, const DataOptions& d,
                                        const Model* streamer = nullptr) {
    const data::SequenceFrameOptions o = sequence_options(m, d);
    const TrackHistoryOptions h = d.history.value_or(TrackHistoryOptions{});
    if (m.temporal && h.estimates > 0 && streamer)
        return run_stream(*streamer, drives, o, {.history = h, .own_estimates = true});
    return data::sequence_frames(drives, o);
}

template <class Model>
std::vector<Frame> load_root_frames(const std::filesystem::path& root, const std::string& split, const ModelInfo& m,
                                    const DataOptions& d, bool keep_frames_without_targets = false,
                                    const Model* streamer = nullptr) {
    if (!data::is_tracking_root(root) && !m.temporal)
        return data::load_frames(root, split, frame_options(m, d, keep_frames_without_targets));
    const std::vector<data::Sequence> drives = read_tracking_drives(root, split, m);
    return load_sequence_frames(std::span<const data::Sequence>(drives), m, d, streamer);
}

namespace detail {
struct PredictorModel {
    virtual ~PredictorModel() = default;
    virtual std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame* const> frames) const = 0;
    virtual std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame> frames) const = 0;
    virtual nn::Precision set_precision(nn::Precision p, nn::Engine e) = 0;
    virtual nn::Precision precision() const = 0;
    virtual nn::Engine engine() const = 0;
};

template <class Est>
struct EstimatorModel final : PredictorModel {
    Est est = make<Est>();
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame* const> frames) const override {
        return est.predict(frames);
    }
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame> frames) const override {
        return est.predict(frames);
    }
    nn::Precision set_precision(nn::Precision p, nn::Engine e) override { return est.set_weight_precision(p, e); }
    nn::Precision precision() const override { return est.weight_precision(); }
    nn::Engine engine() const override { return est.inference_engine(); }
};
}  // namespace detail

class Predictor {
public:
    std::vector<TargetPrediction> predict(const Frame& frame) const {
        const Frame* p = &frame;
        return std::move(model_->predict(std::span<const Frame* const>(&p, 1)).front());
    }
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame* const> frames) const {
        return model_->predict(frames);
    }
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame> frames) const {
        return model_->predict(frames);
    }

    const ModelInfo& info() const { return *info_; }
    const ModelFile& file() const { return file_; }  // path, catalogue name, data options, metadata
    const DataOptions& data() const { return file_.data; }
    const std::map<std::string, std::string>& metadata() const { return file_.metadata; }
    // The options that read a root as training did (models::frame_options).
    data::FrameOptions frame_options(bool keep_frames_without_targets = false) const {
        return models::frame_options(*info_, file_.data, keep_frames_without_targets);
    }
    // The frames of a split of an object or a tracking root read for this model (load_root_frames;
    // a temporal model that takes its own estimates streams each drive).
    std::vector<Frame> load_frames(const std::filesystem::path& root, const std::string& split,
                                   bool keep_frames_without_targets = false) const {
        return load_root_frames(root, split, *info_, file_.data, keep_frames_without_targets, this);
    }
    // Whether load ran the parity sample, and why not when it did not (empty when it did).
    bool sample_checked() const { return sample_checked_; }
    const std::string& load_note() const { return load_note_; }

    // Estimator::set_weight_precision: returns the precision in effect (fp32 where no part of
    // the model can run bf16 here). fp32 runs a trunk on oneDNN where built in (the default), or
    // on r4d's own code with Engine::reference.
    nn::Precision set_precision(nn::Precision p, nn::Engine e = nn::fastest_exact_engine()) {
        return model_->set_precision(p, e);
    }
    nn::Precision precision() const { return model_->precision(); }
    nn::Engine engine() const { return model_->engine(); }  // a trunk's (reference without one)

    // The estimator itself when it is an Est; else nullptr.
    template <class Est>
    const Est* estimator() const {
        const auto* m = dynamic_cast<const detail::EstimatorModel<Est>*>(model_.get());
        return m ? &m->est : nullptr;
    }

private:
    friend Predictor open(const std::string& model, const OpenOptions& options);
    std::shared_ptr<detail::PredictorModel> model_;
    const ModelInfo* info_ = nullptr;
    ModelFile file_;
    bool sample_checked_ = false;
    std::string load_note_;
};

// Opens `model` (a file, or a bundled model's name: read_model_file) as its composition and
// loads its weights (Estimator::load, with the parity sample unless options say off).
inline Predictor open(const std::string& model, const OpenOptions& options = {}) {
    Predictor p;
    p.file_ = read_model_file(model, options.folders, options.where);
    with_model(p.file_.name, [&](const ModelInfo& info, auto* tag) {
        using Est = std::remove_pointer_t<decltype(tag)>;
        auto m = std::make_shared<detail::EstimatorModel<Est>>();
        const auto report = m->est.load(p.file_.path, options.sample_check == SampleCheck::off ? Est::SampleCheck::off
                                                                                                : Est::SampleCheck::on);
        p.sample_checked_ = report.sample_checked;
        p.load_note_ = report.note;
        p.info_ = &info;
        p.model_ = std::move(m);
    });
    if (options.precision != nn::Precision::fp32 || options.engine != nn::fastest_exact_engine())
        p.set_precision(options.precision, options.engine);
    return p;
}

}  // namespace r4d::models

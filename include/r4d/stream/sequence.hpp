#pragma once
// A tracking root's sequence (data/sequences.hpp) as a Stream's input, and a Stream run over it.
//
// stream_frames gives every frame of the sequence in time order, as a tracker and a LiDAR would
// hand it to r4d::Stream: the targets by the pseudo long-range rule with their track ids, the
// frame's own references (LiDAR), the ego pose, and each LiDAR detection of a track as a
// measurement with the camera's box of it. The tracker's imperfections and the box noise are
// data::sequence_frames's, drawn the same way, so a Stream fed these frames sees the history the
// batch path builds (test "r4d::Stream fed frame by frame equals the batch path").
//
// run_stream feeds them to one Stream and returns the frames as the model saw them: with the
// track history (and the model's own estimates, if asked) among their references. Evaluating the
// model on them gives the streamed predictions; another model can train on them.
//
// streamed_training_frames gives what a model that takes its own estimates trains on: drives as
// a model streams them, by a model that did not train on those drives (the recipe of `r4d train
// --model geometry-temporal` and of `r4d-reproduce sim --table temporal`).
#include <span>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "r4d/data/sequence_frames.hpp"
#include "r4d/stream/stream.hpp"

namespace r4d {

inline std::vector<StreamFrame> stream_frames(const data::Sequence& original, const data::SequenceFrameOptions& options) {
    data::SequenceFrameOptions present = options;
    present.history.reset();
    present.keep_frames_without_targets = true;  // their measurements still feed the history
    const std::vector<Frame> frames = data::sequence_frames(original, present);
    const data::Sequence s = data::with_imperfections(original, options.tracker);
    const int width = options.width > 0 ? options.width : s.width, height = options.height > 0 ? options.height : s.height;
    const auto boxes = data::detail::camera_boxes(s, options.box_noise, options.seed, width, height);
    require(frames.size() == s.frames.size(), "r4d::stream_frames", "sequence ", s.id, ": ", frames.size(),
            " frames for ", s.frames.size(), " time steps");
    std::vector<StreamFrame> out;
    out.reserve(frames.size());
    for (std::size_t i = 0; i < frames.size(); ++i) {
        const data::TrackingFrame& f = s.frames[i];
        const Frame& frame = frames[i];
        StreamFrame in{frame.id, f.index / s.rate, f.pose, frame.camera, frame.width, frame.height,
                       frame.image, frame.targets, frame.references, {}};
        for (const auto& d : f.lidar)
            if (const auto label = data::detail::label_of(f, d.track_id))  // a measurement needs the camera's box
                in.measurements.push_back({d.track_id, boxes[i][*label], d.object.location, d.object.type,
                                           d.object.score.value_or(1.0)});
        out.push_back(std::move(in));
    }
    return out;
}

template <class Model>
std::vector<Frame> run_stream(const Model& model, std::span<const StreamFrame> frames, const StreamOptions& options = {}) {
    Stream<Model> stream(model, options);
    std::vector<Frame> seen;
    for (const StreamFrame& in : frames) {
        stream.push(in);
        if (!in.targets.empty()) seen.push_back(stream.last_frame());
    }
    return seen;
}

// Each drive streamed afresh (one Stream per drive), its frames as the model saw them, in order.
template <class Model>
std::vector<Frame> run_stream(const Model& model, std::span<const data::Sequence> drives,
                              const data::SequenceFrameOptions& frames, const StreamOptions& options = {}) {
    std::vector<Frame> seen;
    for (const data::Sequence& q : drives)
        for (Frame& f : run_stream(model, stream_frames(q, frames), options)) seen.push_back(std::move(f));
    return seen;
}

// A model that ignores the "estimate" references: it streams the frames another model trains on,
// and never saw estimates itself.
template <class Model>
struct WithoutEstimates {
    const Model* model;
    std::vector<TargetPrediction> predict(const Frame& f) const {
        Frame g = f;
        std::erase_if(g.references, [](const Reference& r) { return r.past && !r.past->measured; });
        return model->predict(g);
    }
};

// The training frames of a model that takes its own estimates: alternate drives form two halves;
// each half is streamed (with `stream`'s own estimates) by a model that `fit` trains on the other
// half's batch frames (their LiDAR past only) and that ignores estimates, so that the estimates
// have the errors of a model on drives it did not see. fit(std::vector<Frame>) returns the model
// by pointer (std::unique_ptr<Est>: an Estimator does not move). The frames of half 0's streamed
// drives come first. Needs two drives or more.
template <class Fit>
std::vector<Frame> streamed_training_frames(std::span<const data::Sequence> drives, const data::SequenceFrameOptions& options,
                                            const StreamOptions& stream, Fit&& fit) {
    require(drives.size() >= 2, "r4d::streamed_training_frames", "needs two drives or more to stream each half by a "
            "model of the other, got ", drives.size());
    std::vector<Frame> out;
    for (const int half : {0, 1}) {
        std::vector<data::Sequence> fitted, streamed;
        for (std::size_t q = 0; q < drives.size(); ++q) (int(q % 2) == half ? fitted : streamed).push_back(drives[q]);
        const auto model = fit(data::sequence_frames(fitted, options));
        using Model = std::remove_cvref_t<decltype(*model)>;
        for (Frame& f : run_stream(WithoutEstimates<Model>{&*model}, streamed, options, stream)) out.push_back(std::move(f));
    }
    return out;
}

}  // namespace r4d

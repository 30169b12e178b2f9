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
#include <span>
#include <string>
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

}  // namespace r4d

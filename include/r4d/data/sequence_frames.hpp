#pragma once
// A sequence (data/sequences.hpp) as the Frames an estimator consumes, one per time step: targets by
// the pseudo long-range rule with their track ids; references from this frame's LiDAR detections
// and, with a TrackHistory, from each target track's earlier LiDAR measurements (its box as the
// camera saw it then, the distance LiDAR measured then, the age and the ego's advance since). The
// model's own earlier estimates come in only when streaming (r4d::Stream keeps them).
//
// A tracker's imperfections apply first (TrackerImperfections), then detector-like box noise:
// one draw per track and frame, shared by the target, its LiDAR reference in that frame and its
// past observations later, as one camera box would be.
#include "r4d/core/eigen.hpp"

#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "r4d/core/box_noise.hpp"
#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/data/frames.hpp"
#include "r4d/data/pseudo_long_range.hpp"
#include "r4d/data/sequences.hpp"
#include "r4d/graph/graph.hpp"
#include "r4d/references/references.hpp"

namespace r4d::data {

struct SequenceFrameOptions {
    PseudoLongRangeRule rule{};                                      // targets
    std::optional<LidarOptions> lidar = LidarOptions{};             // this frame's LiDAR references
    std::optional<TrackHistoryOptions> history = TrackHistoryOptions{};  // nullopt: single-frame references
    TrackerImperfections tracker{};
    double box_noise = 0;                                            // share of a box's side (core/box_noise.hpp)
    int width = 0, height = 0;                                       // image size; 0: the sequence's
    bool keep_frames_without_targets = false;
    std::uint64_t seed = 1;
};

namespace detail {

// The camera's box of every label of every frame, with the box noise drawn once per label.
inline std::vector<std::vector<Box2D>> camera_boxes(const Sequence& s, double noise, std::uint64_t seed, int width,
                                                    int height) {
    std::vector<std::vector<Box2D>> boxes(s.frames.size());
    for (const TrackingFrame& f : s.frames) {
        Rng rng(seed ^ (0x9e3779b97f4a7c15ULL * std::uint64_t(f.index + 1)) ^ std::hash<std::string>{}(s.id));
        for (const auto& t : f.labels)
            boxes[std::size_t(f.index)].push_back(noise > 0 && !t.object.is_dont_care()
                                                      ? jitter_box(t.object.box, noise, width, height, rng)
                                                      : t.object.box);
    }
    return boxes;
}

inline std::optional<std::size_t> label_of(const TrackingFrame& f, int track) {
    for (std::size_t i = 0; i < f.labels.size(); ++i)
        if (f.labels[i].track_id == track) return i;
    return std::nullopt;
}

}  // namespace detail

// The frames of one sequence, in time order (Frame::id "<seq>/<frame>").
inline std::vector<Frame> sequence_frames(const Sequence& original, const SequenceFrameOptions& options) {
    options.rule.validate();
    if (options.lidar) options.lidar->validate();
    if (options.history) options.history->validate();
    check_box_noise_fraction(options.box_noise);
    const Sequence s = with_imperfections(original, options.tracker);
    const int width = options.width > 0 ? options.width : s.width, height = options.height > 0 ? options.height : s.height;
    require(width > 0 && height > 0, "sequence " + s.id, "no image size: give SequenceFrameOptions::width and height");
    const auto boxes = detail::camera_boxes(s, options.box_noise, options.seed, width, height);
    std::optional<LidarSource> lidar;
    if (options.lidar) lidar.emplace(*options.lidar);
    std::optional<TrackHistory> history;
    if (options.history) history.emplace(*options.history);
    const double max_age = options.history ? options.history->max_age : 0;

    std::vector<Frame> frames;
    for (const TrackingFrame& f : s.frames) {
        Frame frame;
        frame.id = s.id + "/" + std::to_string(f.index);
        frame.camera = s.calibration.p2;
        frame.width = width, frame.height = height;
        const auto& box_now = boxes[std::size_t(f.index)];
        for (std::size_t i = 0; i < f.labels.size(); ++i) {
            const auto& t = f.labels[i];
            if (options.rule.is_target(t.object))
                frame.targets.push_back(Target{box_now[i], t.object.type, t.object.distance(), t.track_id});
        }
        if (frame.targets.empty() && !options.keep_frames_without_targets) continue;

        SceneRecord scene;
        scene.id = frame.id;
        scene.camera = frame.camera;
        scene.width = width, scene.height = height;
        for (const auto& d : f.lidar) {
            Object3D o = d.object;
            if (const auto label = detail::label_of(f, d.track_id)) o.box = box_now[*label];
            scene.detections.push_back(std::move(o));
        }
        if (history) {
            const Eigen::Isometry3d now_from_first = f.pose.inverse();
            const int reach = int(std::ceil(max_age * s.rate));
            for (const Target& target : frame.targets) {
                if (target.track < 0) continue;
                for (int p = std::max(0, f.index - reach); p < f.index; ++p) {
                    const TrackingFrame& past = s.frames[std::size_t(p)];
                    for (const auto& d : past.lidar) {
                        if (d.track_id != target.track) continue;
                        const auto label = detail::label_of(past, d.track_id);
                        if (!label) continue;  // the camera did not see it then: no box
                        const Eigen::Vector3d then = d.object.location;
                        const Eigen::Vector3d carried = now_from_first * (past.pose * then);
                        TrackObservation o;
                        o.box = boxes[std::size_t(p)][*label];
                        o.distance = d.object.distance();
                        o.type = d.object.type;
                        o.confidence = d.object.score.value_or(1.0);
                        o.past = PastObservation{target.track, double(f.index - p) / s.rate, then.z() - carried.z(), true, 0};
                        scene.history.push_back(o);
                    }
                }
            }
        }
        Rng rng(detail::frame_seed(options.seed, frame.id));
        if (lidar)
            for (Reference& r : collect_references(*lidar, scene, rng)) frame.references.push_back(std::move(r));
        if (history)
            for (Reference& r : collect_references(*history, scene, rng)) frame.references.push_back(std::move(r));
        graph::validate(frame);
        frames.push_back(std::move(frame));
    }
    return frames;
}

// The frames of several sequences, one after the other.
inline std::vector<Frame> sequence_frames(std::span<const Sequence> sequences, const SequenceFrameOptions& options) {
    std::vector<Frame> out;
    for (const Sequence& s : sequences)
        for (Frame& f : sequence_frames(s, options)) out.push_back(std::move(f));
    return out;
}

}  // namespace r4d::data

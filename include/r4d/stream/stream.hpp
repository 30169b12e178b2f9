#pragma once
// r4d::Stream: one sequence's state around a const, shared model, fed frame by frame. The stream
// keeps what a track's past offers as references itself: the LiDAR measurements of each track
// (kind "past") and, optionally, the model's own estimates with their spread (kind "estimate"),
// each with its time and the ego's pose, and hands them to the model through TrackHistory as the
// batch path (data::sequence_frames) does. A frame's own references (LiDAR, radar, map) come in
// with it. One model serves any number of streams on any threads (Estimator::predict is const
// and thread-safe); a Stream itself is used by one thread at a time.
#include "r4d/core/eigen.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/graph/graph.hpp"
#include "r4d/references/scene.hpp"
#include "r4d/references/track_history.hpp"

namespace r4d {

// A sensor's measurement of a track in one frame (a LiDAR detection associated to a camera track).
struct TrackMeasurement {
    int track = -1;
    Box2D box;                                           // the track's image box in this frame
    Eigen::Vector3d location = Eigen::Vector3d::Zero();  // camera frame, metres; z is the distance
    std::string type{};
    double confidence = 1.0;
};

struct StreamFrame {
    std::string id;
    double time = 0;  // seconds, increasing along the stream
    // This frame's camera frame to a fixed frame (the first frame's, say): the ego's motion.
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    Camera camera;
    int width = 0, height = 0;
    SharedImage image;                          // shared with the Frame it becomes (no pixel copied)
    std::vector<Target> targets;                // with their track ids
    std::vector<Reference> references;          // this frame's own (LiDAR, radar, map)
    std::vector<TrackMeasurement> measurements; // this frame's measurements of tracks
};

struct StreamOptions {
    TrackHistoryOptions history{};
    // Keep the model's estimates of the targets as "estimate" references for later frames (the
    // estimates of history.estimates > 0 only).
    bool own_estimates = true;
};

template <class Model>
class Stream {
public:
    explicit Stream(const Model& model, StreamOptions options = {})
        : model_(&model), opt_(options), history_(options.history) {}

    // The model's predictions for `in`, with the history so far; then `in` joins the history.
    auto push(const StreamFrame& in) {
        require(!last_time_ || in.time > *last_time_, "r4d::Stream", "frame '", in.id, "' at ", in.time,
                " s does not follow the previous frame at ", last_time_.value_or(0), " s");
        require(in.pose.matrix().allFinite(), "r4d::Stream", "frame '", in.id, "': non-finite pose");
        frame_ = Frame{in.id, in.camera, in.width, in.height, in.image, std::nullopt, in.targets, in.references};
        SceneRecord scene;
        scene.id = in.id;
        scene.camera = in.camera;
        scene.width = in.width, scene.height = in.height;
        const Eigen::Isometry3d now_from_fixed = in.pose.inverse();
        for (const Target& t : in.targets) {
            const auto it = tracks_.find(t.track);
            if (t.track < 0 || it == tracks_.end()) continue;
            for (const Observation& o : it->second) {
                const double age = in.time - o.time;
                if (age > opt_.history.max_age) continue;
                const Eigen::Vector3d carried = now_from_fixed * (o.pose * o.location);
                scene.history.push_back(TrackObservation{
                    o.box, o.location.z(), o.type, o.confidence,
                    PastObservation{t.track, age, o.location.z() - carried.z(), o.measured, o.spread}});
            }
        }
        Rng unused(0);
        for (Reference& r : collect_references(history_, scene, unused)) frame_.references.push_back(std::move(r));
        graph::validate(frame_);
        auto predictions = model_->predict(frame_);

        for (const TrackMeasurement& m : in.measurements) {
            require(m.track >= 0 && m.location.allFinite() && m.location.z() > 0, "r4d::Stream", "frame '", in.id,
                    "': a measurement needs a track id and a finite location in front of the camera");
            remember(m.track, {in.time, in.pose, m.box, m.location, m.type, m.confidence, true, 0.0});
        }
        if (opt_.own_estimates && opt_.history.estimates > 0)
            for (std::size_t i = 0; i < in.targets.size(); ++i) {
                const Target& t = in.targets[i];
                if (t.track < 0) continue;
                const double d = predictions[i].distance;
                const double spread = predictions[i].raw_spread;  // uncalibrated: see TargetPrediction
                // Where the estimate puts the object: on the ray through its box's bottom centre.
                const Eigen::Vector3d at((t.box.center_x() - in.camera.cx()) * d / in.camera.fx(),
                                         (t.box.y2() - in.camera.cy()) * d / in.camera.fy(), d);
                remember(t.track, {in.time, in.pose, t.box, at, t.type, std::exp(-spread / (0.1 * d)), false, spread});
            }
        for (auto it = tracks_.begin(); it != tracks_.end();) {  // the past beyond reach is forgotten
            auto& seen = it->second;
            while (!seen.empty() && in.time - seen.front().time > opt_.history.max_age) seen.pop_front();
            forget_unreachable_estimates(seen);
            it = seen.empty() ? tracks_.erase(it) : std::next(it);
        }
        last_time_ = in.time;
        return predictions;
    }

    // The frame the model saw last (its references include the track history's).
    const Frame& last_frame() const { return frame_; }
    // How many observations the stream holds (all tracks).
    std::size_t observations() const {
        std::size_t n = 0;
        for (const auto& [track, seen] : tracks_) n += seen.size();
        return n;
    }

private:
    struct Observation {
        double time = 0;
        Eigen::Isometry3d pose;
        Box2D box;
        Eigen::Vector3d location;
        std::string type;
        double confidence = 1;
        bool measured = true;
        double spread = 0;
    };
    void remember(int track, Observation o) { tracks_[track].push_back(std::move(o)); }
    // TrackHistory takes a track's most recent estimates only, so older ones are never read again:
    // without this a track would hold max_age of them (300 at 10 Hz), each carried into every
    // frame's scene (bench_stream, 10 targets: 1.8 -> 0.4 ms a frame).
    void forget_unreachable_estimates(std::deque<Observation>& seen) const {
        const auto keep = static_cast<std::ptrdiff_t>(opt_.history.estimates);
        auto extra = std::count_if(seen.begin(), seen.end(), [](const Observation& o) { return !o.measured; }) - keep;
        for (auto o = seen.begin(); extra > 0 && o != seen.end();)  // oldest first
            if (!o->measured) o = seen.erase(o), --extra;
            else ++o;
    }

    const Model* model_;
    StreamOptions opt_;
    TrackHistory history_;
    std::map<int, std::deque<Observation>> tracks_;
    std::optional<double> last_time_;
    Frame frame_;
};

}  // namespace r4d

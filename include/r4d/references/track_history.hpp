#pragma once
// TrackHistory: a track's own past as references (the R4D paper's future work: "fusing past
// object detections as references"). For each track of the scene's history it keeps a bounded
// few observations, each a reference of its own kind:
//   "past"      measured by LiDAR when the track was near: the farthest ones (nearest the LiDAR
//               range's edge, so the least size change to now), the most recent among equals;
//   "estimate"  the model's own earlier estimates with their spread: the most recent ones.
// Each keeps its box and distance then and its PastObservation (track, age, the ego's advance
// since); the temporal pair features (TemporalFeatures) read them. It composes with the other
// sources in one graph: Combined<LidarSource, TrackHistory>.
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/references/scene.hpp"

namespace r4d {

struct TrackHistoryOptions {
    int measured = 8;      // per track: LiDAR measurements kept (8 against 2: each past box's
                           // noise averages out; noisy boxes, batch temporal R4D on measured
                           // tracks 3.3 against 4.0 % Abs Rel on the development drives)
    int estimates = 8;     // per track: the model's own estimates kept, the most recent (on the
                           // development drives, noisy boxes, streamed temporal R4D: 8 against 4
                           // took measured tracks 3.4 -> 2.5 % Abs Rel and never-measured ones
                           // 5.2 -> 5.4; 4 every 2x older, 0.1-0.8 s: 3.3 and 5.4; 4 beat 1)
    double max_age = 30;   // seconds: older observations are left out

    void validate() const {
        const char* w = "TrackHistoryOptions";
        require(measured >= 0 && measured <= 100, w, "measured must be 0..100, got ", measured);
        require(estimates >= 0 && estimates <= 100, w, "estimates must be 0..100, got ", estimates);
        require(std::isfinite(max_age) && max_age > 0, w, "max_age must be a positive time, got ", max_age);
    }
};

// The kinds of the track's past, named (and so numbered) when a TrackHistory is made.
inline ReferenceKind past_kind() { return reference_kind("past"); }
inline ReferenceKind estimate_kind() { return reference_kind("estimate"); }

class TrackHistory {
public:
    using Options = TrackHistoryOptions;

    TrackHistory() : TrackHistory(Options{}) {}
    explicit TrackHistory(Options options) : opt_(options), past_(past_kind()), estimate_(estimate_kind()) {
        opt_.validate();
    }
    const Options& options() const { return opt_; }
    static constexpr const char* name() { return "TrackHistory"; }

    // By track id, then measured before estimated, each in its order of preference.
    std::vector<Reference> references(const SceneRecord& scene, Rng&) const {
        const std::string where = detail::scene_where(scene, name());
        std::map<int, std::vector<const TrackObservation*>> tracks;
        for (std::size_t i = 0; i < scene.history.size(); ++i) {
            const TrackObservation& o = scene.history[i];
            require(o.past.track >= 0, where, "history ", i, " has no track id");
            require(std::isfinite(o.distance) && o.distance > 0 && std::isfinite(o.past.age) && o.past.age >= 0, where,
                    "history ", i, " needs a finite positive distance and a non-negative age, got ", o.distance,
                    " m and ", o.past.age, " s");
            if (o.past.age <= opt_.max_age) tracks[o.past.track].push_back(&o);
        }
        std::vector<Reference> out;
        for (auto& [track, seen] : tracks) {
            std::vector<const TrackObservation*> measured, estimated;
            for (const TrackObservation* o : seen) (o->past.measured ? measured : estimated).push_back(o);
            std::sort(measured.begin(), measured.end(), [](const auto* a, const auto* b) {
                return a->distance > b->distance || (a->distance == b->distance && a->past.age < b->past.age);
            });
            std::sort(estimated.begin(), estimated.end(), [](const auto* a, const auto* b) { return a->past.age < b->past.age; });
            const auto add = [&](const std::vector<const TrackObservation*>& from, int keep, ReferenceKind kind) {
                for (int k = 0; k < std::min<int>(keep, int(from.size())); ++k) {
                    const TrackObservation& o = *from[std::size_t(k)];
                    const auto box = detail::visible_box(o.box, scene.width, scene.height);
                    if (!box) continue;
                    out.push_back(Reference{*box, o.distance, kind, std::clamp(o.confidence, 0.0, 1.0), o.type, o.past});
                }
            };
            add(measured, opt_.measured, past_);
            add(estimated, opt_.estimates, estimate_);
        }
        return out;
    }

private:
    Options opt_;
    ReferenceKind past_, estimate_;
};

}  // namespace r4d

#pragma once
// Baselines that use a track's past, on frames of sequences (data/sequence_frames.hpp: targets
// with their track ids, a track's own LiDAR past among the references):
//   SizeRatioRule<F>   the geometric rule d_now = d_then h_then / h_now from the latest LiDAR
//                      measurement of the target's own track; targets without one get F's estimate;
//   KalmanSmoothed<F>  F's single-frame estimates (DisNet's, say) filtered along each track by a
//                      constant-velocity Kalman filter, the measurement variance from F's relative
//                      residuals on held-out training frames.
// Both keep the interface of the other baselines (fit, predict) for eval::evaluate; the Kalman
// filter is causal and needs each sequence's frames in time order (as sequence_frames gives
// them, ids "<sequence>/<frame>"), and `rate` frames per second.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "r4d/baselines/samples.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/frame.hpp"

namespace r4d::baselines {

template <class Fallback>
class SizeRatioRule {
public:
    explicit SizeRatioRule(Fallback fallback = Fallback()) : fallback_(std::move(fallback)) {}
    double fit(std::span<const Frame> train) { return fallback_.fit(train); }

    std::vector<std::vector<Prediction>> predict(std::span<const Frame* const> frames) {
        auto out = fallback_.predict(frames);
        std::vector<std::vector<Prediction>> result(frames.size());
        for (std::size_t f = 0; f < frames.size(); ++f) {
            const Frame& frame = *frames[f];
            for (std::size_t t = 0; t < frame.targets.size(); ++t) {
                const Target& target = frame.targets[t];
                const Reference* latest = nullptr;
                for (const Reference& r : frame.references)
                    if (r.past && r.past->measured && target.track >= 0 && r.past->track == target.track &&
                        (!latest || r.past->age < latest->past->age))
                        latest = &r;
                result[f].push_back({latest ? latest->distance * latest->box.height() / target.box.height()
                                            : out[f][t].distance});
            }
        }
        return result;
    }

private:
    Fallback fallback_;
};

struct KalmanOptions {
    double rate = 10;       // frames per second
    // The process noise of the relative motion (m/s^2): the candidate with the lowest Abs Rel on
    // the held-out training frames is used.
    std::vector<double> accelerations{0.5, 1, 2, 4, 8, 16};
    double initial_speed_sigma = 40;  // m/s: a new track's relative speed is unknown (oncoming: 50 m/s)
    double holdout = 0.2;   // share of the training frames that measure the residuals and choose
    void validate() const {
        require(std::isfinite(rate) && rate > 0 && !accelerations.empty() && initial_speed_sigma > 0 && holdout > 0 &&
                    holdout < 1,
                "baselines::KalmanOptions", "rate and the speed sigma must be positive, accelerations given, holdout in (0, 1)");
        for (double a : accelerations)
            require(std::isfinite(a) && a > 0, "baselines::KalmanOptions", "accelerations must be positive, got ", a);
    }
};

template <class Fallback>
class KalmanSmoothed {
public:
    explicit KalmanSmoothed(Fallback fallback = Fallback(), KalmanOptions options = {})
        : fallback_(std::move(fallback)), opt_(options) {
        opt_.validate();
    }

    // Fits F on the first (1 - holdout) of the frames, measures its relative residuals on the
    // rest (frames of the same sequences follow each other: a cut by position keeps most
    // sequences whole) and chooses the process noise there, then refits F on all of them.
    double fit(std::span<const Frame> train) {
        require(train.size() >= 2, "baselines::KalmanSmoothed::fit", "need at least two training frames");
        const std::size_t cut = std::clamp<std::size_t>(std::size_t(double(train.size()) * (1 - opt_.holdout)), 1,
                                                        train.size() - 1);
        fallback_.fit(train.subspan(0, cut));
        std::vector<const Frame*> held;
        for (std::size_t i = cut; i < train.size(); ++i) held.push_back(&train[i]);
        const auto single = fallback_.predict(held);
        double sum = 0;
        long n = 0;
        for (std::size_t f = 0; f < held.size(); ++f)
            for (std::size_t t = 0; t < held[f]->targets.size(); ++t) {
                const double e = single[f][t].distance / *held[f]->targets[t].distance - 1;
                sum += e * e, ++n;
            }
        relative_sigma_ = n > 0 ? std::sqrt(sum / double(n)) : 0.1;
        double best = std::numeric_limits<double>::infinity(), chosen = opt_.accelerations.front();
        for (double a : opt_.accelerations) {
            acceleration_ = a;
            reset();
            const auto smoothed = filter(held, single);
            double abs_rel = 0;
            for (std::size_t f = 0; f < held.size(); ++f)
                for (std::size_t t = 0; t < held[f]->targets.size(); ++t)
                    abs_rel += std::abs(smoothed[f][t].distance / *held[f]->targets[t].distance - 1);
            if (abs_rel < best) best = abs_rel, chosen = a;
        }
        acceleration_ = chosen;
        reset();
        return fallback_.fit(train);
    }
    double relative_sigma() const { return relative_sigma_; }
    double acceleration() const { return acceleration_; }
    // Forgets every track: the next predict starts the sequences afresh (the fit is kept).
    void reset() { tracks_.clear(); }

    std::vector<std::vector<Prediction>> predict(std::span<const Frame* const> frames) {
        return filter(frames, fallback_.predict(frames));
    }

private:
    // F's estimates `measured` of `frames`, filtered along each track (the filter's state persists).
    std::vector<std::vector<Prediction>> filter(std::span<const Frame* const> frames,
                                                const std::vector<std::vector<Prediction>>& measured) {
        std::vector<std::vector<Prediction>> out(frames.size());
        for (std::size_t f = 0; f < frames.size(); ++f) {
            const Frame& frame = *frames[f];
            const auto [sequence, index] = split_id(frame.id);
            for (std::size_t t = 0; t < frame.targets.size(); ++t) {
                const double z = measured[f][t].distance, r = std::pow(relative_sigma_ * z, 2);
                const int track = frame.targets[t].track;
                if (track < 0) {
                    out[f].push_back({z});
                    continue;
                }
                State& s = tracks_[{sequence, track}];
                if (s.frame < 0 || index <= s.frame) {
                    // A new track (or a sequence replayed): its relative speed unknown.
                    s = State{z, 0, r, 0, opt_.initial_speed_sigma * opt_.initial_speed_sigma, index};
                } else {
                    const double dt = (index - s.frame) / opt_.rate, q = acceleration_ * acceleration_;
                    // Predict: x = F x, P = F P F' + Q (constant velocity, white acceleration).
                    s.d += s.v * dt;
                    const double p00 = s.p00 + dt * (2 * s.p01 + dt * s.p11) + q * dt * dt * dt * dt / 4;
                    const double p01 = s.p01 + dt * s.p11 + q * dt * dt * dt / 2;
                    const double p11 = s.p11 + q * dt * dt;
                    // Update with the measurement z (variance r).
                    const double k0 = p00 / (p00 + r), k1 = p01 / (p00 + r), innovation = z - s.d;
                    s.d += k0 * innovation, s.v += k1 * innovation;
                    s.p00 = (1 - k0) * p00, s.p01 = (1 - k0) * p01, s.p11 = p11 - k1 * p01;
                    s.frame = index;
                }
                out[f].push_back({std::max(s.d, 1.0)});
            }
        }
        return out;
    }

    struct State {
        double d = 0, v = 0;              // distance (m) and its rate (m/s)
        double p00 = 0, p01 = 0, p11 = 0;  // their covariance
        int frame = -1;
    };
    // "<sequence>/<frame>" -> (sequence, frame); an id without one is a sequence of its own.
    static std::pair<std::string, int> split_id(const std::string& id) {
        const std::size_t slash = id.rfind('/');
        require(slash != std::string::npos && slash + 1 < id.size(), "baselines::KalmanSmoothed",
                "frame id '", id, "' is not '<sequence>/<frame>'");
        int frame = 0;
        const auto [end, ec] = std::from_chars(id.data() + slash + 1, id.data() + id.size(), frame);
        require(ec == std::errc() && end == id.data() + id.size(), "baselines::KalmanSmoothed", "frame id '", id,
                "' is not '<sequence>/<frame>'");
        return {id.substr(0, slash), frame};
    }

    Fallback fallback_;
    KalmanOptions opt_;
    double relative_sigma_ = 0.1;
    double acceleration_ = 2;
    std::map<std::pair<std::string, int>, State> tracks_;
};

}  // namespace r4d::baselines

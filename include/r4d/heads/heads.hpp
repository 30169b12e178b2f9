#pragma once
// Distance heads, each owning its role (the DistanceHead contract, model/concepts.hpp). Both are
// MLPs (Linear + LayerNorm + ReLU blocks, then a bare Linear to one output) whose output is in
// units of the estimator's distance scale:
//   AbsoluteHead  on the head input of every target: the target's distance;
//   RelativeHead  on every pair embedding: d_target - d_reference. As the first head it predicts
//                 the distance, sum_p w_p (d_ref_p + relative_p) (R4D-Relative:
//                 heads<RelativeHead, AbsoluteHead>); after another head it is auxiliary
//                 supervision only (R4D: heads<AbsoluteHead, RelativeHead>).
//   LaplaceHead   the absolute head with an uncertainty: the distance, and the scale of a
//                 Laplace distribution of its error (TargetPrediction::spread, ::interval).
// Both take SmoothL1 losses; the absolute head weighs its loss by LossWeights::absolute, the
// relative head by LossWeights::relative.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <string_view>

#include "r4d/model/concepts.hpp"
#include "r4d/nn/loss.hpp"
#include "r4d/nn/mlp.hpp"

namespace r4d {

namespace detail {
// pair_width -> Hidden -> Hidden -> 1.
template <int Hidden>
class HeadMlp {
public:
    // The per-call buffers of infer, and the output it leaves there.
    struct Scratch {
        nn::MLP<>::Scratch mlp;
        const Matrix* out = nullptr;
    };

    void setup(const SetupInfo& info, Rng& rng) {
        require(info.pair_width > 0, "distance head", "needs an input width (pair_width is 0)");
        mlp_ = nn::MLP<>({info.pair_width, Hidden, Hidden, 1}, rng, {.last_activation = false});
    }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
    }

protected:
    nn::MLP<> mlp_;
};
}  // namespace detail

template <int Hidden = 256>
class BasicAbsoluteHead : public detail::HeadMlp<Hidden> {
public:
    using Scratch = typename detail::HeadMlp<Hidden>::Scratch;
    static constexpr std::string_view name = "absolute";
    static std::string signature() { return "AbsoluteHead<" + std::to_string(Hidden) + ">"; }

    void forward(const HeadInput& in) { out_ = &this->mlp_.forward(in.targets); }
    void infer(const HeadInput& in, Scratch& s) const {
        s.out = &this->mlp_.infer(in.targets, s.mlp);
    }
    double distance(const HeadInput& in, int t, const Scratch& s) const {
        return (*s.out)(t, 0) * in.distance_scale;
    }
    void describe(const HeadInput&, int, TargetPrediction&, const Scratch&) const {}
    HeadLoss loss(const HeadInput&, const Matrix& labels, const LossWeights& w, HeadGrads& d) {
        nn::SmoothL1Loss loss(static_cast<float>(w.beta));
        const double value = loss.forward(*out_, labels);
        d.targets += this->mlp_.backward(loss.grad() * static_cast<float>(w.absolute));
        return {value, w.absolute};
    }

private:
    const Matrix* out_ = nullptr;  // [targets x 1], the MLP's buffer
};

template <int Hidden = 256>
class BasicRelativeHead : public detail::HeadMlp<Hidden> {
public:
    using Scratch = typename detail::HeadMlp<Hidden>::Scratch;
    static constexpr std::string_view name = "relative";
    static std::string signature() { return "RelativeHead<" + std::to_string(Hidden) + ">"; }

    // On pairs: the first layer shares its target and reference terms (nn::PairProduct).
    void forward(const HeadInput& in) { out_ = in.pairs ? &this->mlp_.forward(*in.pairs) : nullptr; }
    void infer(const HeadInput& in, Scratch& s) const {
        s.out = in.pairs ? &this->mlp_.infer(*in.pairs, s.mlp) : nullptr;
    }
    double distance(const HeadInput& in, int t, const Scratch& s) const {
        const auto& g = in.graph;
        require(g.pairs_of(t) > 0, "RelativeHead",
                "predicting the distance from references needs at least one reference per target; target ", t,
                " has none");
        double d = 0;
        for (int q = g.pair_offsets[t]; q < g.pair_offsets[t + 1]; ++q)
            d += (*in.weights)(q, 0) * (g.pair_ref_distance[q] + (*s.out)(q, 0) * in.distance_scale);
        return d;
    }
    void describe(const HeadInput& in, int t, TargetPrediction& p, const Scratch& s) const {
        const auto& g = in.graph;
        p.relative.reserve(static_cast<std::size_t>(g.pairs_of(t)));
        for (int q = g.pair_offsets[t]; q < g.pair_offsets[t + 1]; ++q)
            p.relative.push_back((*s.out)(q, 0) * in.distance_scale);
    }
    // Label of pair q: the target's label minus the reference's distance as the pair sees it.
    HeadLoss loss(const HeadInput& in, const Matrix& labels, const LossWeights& w, HeadGrads& d) {
        if (!in.pairs) return {0.0, w.relative};
        const auto& g = in.graph;
        resize(label_, g.pairs(), 1);
        for (int q = 0; q < g.pairs(); ++q)
            label_(q, 0) = labels(g.pair_target[q], 0) - static_cast<float>(g.pair_ref_distance[q] / in.distance_scale);
        nn::SmoothL1Loss loss(static_cast<float>(w.beta));
        const double value = loss.forward(*out_, label_);
        this->mlp_.backward(loss.grad() * static_cast<float>(w.relative), *d.pairs);
        return {value, w.relative};
    }

private:
    const Matrix* out_ = nullptr;  // [pairs x 1], the MLP's buffer; null without pairs
    Matrix label_;
};

// AbsoluteHead with an uncertainty. The distance mu is the absolute head's, predicted and trained
// as it is (SmoothL1, weight LossWeights::absolute). A second MLP on the same input predicts s,
// and b = m exp(s) + b_min, m = max(mu, min_distance), is the scale of a Laplace distribution of
// the distance's error: a share of the distance, so that the spread grows with the distance by
// itself and s says only how hard the target is. b trains by the Laplace negative
// log-likelihood of the residual, |y - mu| / b + ln b (weight LossWeights::spread), with mu and
// the head input held fixed: the spread learns how far off the distance is and cannot move it.
// The residual is in metres, not in log distance: distance augmentation shifts labels by
// N(0, sigma^2) and leaves some at or below 0. Intervals are in log distance (spread_interval).
// Predictions carry the spread b as the calibration shapes it (SpreadCalibration: each side's
// scale and the tails' shape, fitted on held-out drives by eval::fit_spread_calibration);
// `calibration` is a buffer of its seven numbers (saved, never trained), the identity until
// calibrate_spread sets it.
template <int Hidden = 256>
class BasicLaplaceHead : public detail::HeadMlp<Hidden> {
    using Base = detail::HeadMlp<Hidden>;

public:
    struct Scratch : Base::Scratch {
        nn::MLP<>::Scratch spread_mlp;
        const Matrix* spread = nullptr;
    };
    static constexpr std::string_view name = "laplace";
    // ",log": the spread is a share of the distance (files of the older, metre-scaled head are refused).
    static std::string signature() { return "LaplaceHead<" + std::to_string(Hidden) + ",log>"; }
    static constexpr float min_scale = 1e-3f;     // network units (0.1 m at the default scale)
    static constexpr float min_distance = 0.1f;  // network units: m's floor, for labels shifted near 0

    void setup(const SetupInfo& info, Rng& rng) {
        Base::setup(info, rng);
        spread_ = nn::MLP<>({info.pair_width, Hidden, Hidden, 1}, rng, {.last_activation = false});
        // Start near 5 % of the distance, not exp(0) = 100 %: the likelihood then starts in its working range.
        spread_.blocks().back().linear.bias.value.setConstant(std::log(0.05f));
        calibration_ = nn::Parameter(1, 7, true);
        calibrate_spread({});
    }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        Base::visit_parameters(f, prefix);
        spread_.visit_parameters(f, nn::join(prefix, "spread"));
        f(nn::join(prefix, "calibration"), calibration_);
    }

    void forward(const HeadInput& in) {
        out_ = &this->mlp_.forward(in.targets);
        s_ = &spread_.forward(in.targets);
    }
    void infer(const HeadInput& in, Scratch& s) const {
        s.out = &this->mlp_.infer(in.targets, s.mlp);
        s.spread = &spread_.infer(in.targets, s.spread_mlp);
    }
    double distance(const HeadInput& in, int t, const Scratch& s) const { return (*s.out)(t, 0) * in.distance_scale; }
    void describe(const HeadInput& in, int t, TargetPrediction& p, const Scratch& s) const {
        const double b = scale((*s.spread)(t, 0), (*s.out)(t, 0)) * in.distance_scale;
        p.spread = spread_calibration().apply(p.distance, b);
        p.raw_spread = b;
    }
    HeadLoss loss(const HeadInput&, const Matrix& labels, const LossWeights& w, HeadGrads& d) {
        nn::SmoothL1Loss smooth(static_cast<float>(w.beta));
        const double distance_loss = smooth.forward(*out_, labels);
        d.targets += this->mlp_.backward(smooth.grad() * static_cast<float>(w.absolute));
        const Eigen::Index T = labels.rows();
        resize(ds_, T, 1);
        double nll = 0;
        for (Eigen::Index t = 0; t < T; ++t) {
            const float mu = (*out_)(t, 0);
            const float b = scale((*s_)(t, 0), mu), db = scale_derivative((*s_)(t, 0), mu);
            const float r = std::abs(labels(t, 0) - mu);
            nll += static_cast<double>(r / b + std::log(b));
            ds_(t, 0) = (1.0f / b - r / (b * b)) * db * static_cast<float>(w.spread / static_cast<double>(T));
        }
        nll /= static_cast<double>(T);
        spread_.backward(ds_);  // the input's gradient is dropped: the head input is held fixed
        return {w.absolute * distance_loss + w.spread * nll, 1.0};  // weighted inside: two losses
    }

    // Sets the calibration of the predicted spread (post-hoc, on held-out drives); {} is the identity.
    void calibrate_spread(const SpreadCalibration& c) {
        const std::array<double, 7> v{c.below.factor, c.below.power, c.below.exponent, c.above.factor,
                                      c.above.power, c.above.exponent, c.tail};
        for (double x : v) require(std::isfinite(x), "LaplaceHead::calibrate_spread", "a value is not finite: ", x);
        require(c.below.factor > 0 && c.above.factor > 0 && c.tail > 0, "LaplaceHead::calibrate_spread",
                "the factors and the tail must be positive, got ", c.below.factor, ", ", c.above.factor, " and ", c.tail);
        for (std::size_t i = 0; i < v.size(); ++i) calibration_.value(0, static_cast<Eigen::Index>(i)) = static_cast<float>(v[i]);
    }
    SpreadCalibration spread_calibration() const {
        const auto v = [&](int i) { return static_cast<double>(calibration_.value(0, i)); };
        return {{v(0), v(1), v(2)}, {v(3), v(4), v(5)}, v(6)};
    }

private:
    // b = max(mu, min_distance) exp(s) + min_scale, s clamped to [-15, 15] (where the derivative is 0).
    static float scale(float s, float mu) {
        return std::max(mu, min_distance) * std::exp(std::clamp(s, -15.0f, 15.0f)) + min_scale;
    }
    static float scale_derivative(float s, float mu) {
        return std::abs(s) < 15.0f ? std::max(mu, min_distance) * std::exp(s) : 0.0f;
    }

    nn::MLP<> spread_;
    nn::Parameter calibration_;
    const Matrix* out_ = nullptr;  // [targets x 1], the distance MLP's buffer
    const Matrix* s_ = nullptr;    // [targets x 1], the spread MLP's buffer
    Matrix ds_;
};

using AbsoluteHead = BasicAbsoluteHead<>;
using RelativeHead = BasicRelativeHead<>;
using LaplaceHead = BasicLaplaceHead<>;

}  // namespace r4d

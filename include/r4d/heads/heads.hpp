#pragma once
// Distance heads, each owning its role (the DistanceHead contract, model/concepts.hpp). Both are
// MLPs (Linear + LayerNorm + ReLU blocks, then a bare Linear to one output) whose output is in
// units of the estimator's distance scale:
//   AbsoluteHead  on the head input of every target: the target's distance;
//   RelativeHead  on every pair embedding: d_target - d_reference. As the first head it predicts
//                 the distance, sum_p w_p (d_ref_p + relative_p) (R4D-Relative:
//                 heads<RelativeHead, AbsoluteHead>); after another head it is auxiliary
//                 supervision only (R4D: heads<AbsoluteHead, RelativeHead>).
// Both take SmoothL1 losses; the absolute head weighs its loss by LossWeights::absolute, the
// relative head by LossWeights::relative.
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
        label_.resize(g.pairs(), 1);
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

using AbsoluteHead = BasicAbsoluteHead<>;
using RelativeHead = BasicRelativeHead<>;

}  // namespace r4d

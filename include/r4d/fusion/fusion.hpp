#pragma once
// Fusion policies: how the pair embeddings of one target become one embedding.
//   Mean          every pair weighs 1/n (the paper's R4D-NA);
//   Nearest       the first pair of each target, the nearest reference (R4D-One-Ref);
//   Attention<L>  VectorNet-style global-local attention (the paper's R4D): L subgraph layers of
//                 Linear + LayerNorm + ReLU on every pair, each followed by the mean over the
//                 target's pairs concatenated to every pair; an FC gives one score per pair; the
//                 scores are softmaxed over the target's pairs; the fused embedding is the
//                 weighted sum of the ORIGINAL pair embeddings.
// An empty set (a target without references) gives a zero row and no weights. Pairs come as
// nn::PairRows (column blocks, the target and reference blocks gathered): the first attention
// layer computes its target and reference terms once per target and reference.
#include <array>
#include <string>
#include <vector>

#include "r4d/model/context.hpp"
#include "r4d/nn/activation.hpp"
#include "r4d/nn/layer_norm.hpp"
#include "r4d/nn/linear.hpp"
#include "r4d/nn/pair_rows.hpp"
#include "r4d/nn/set_ops.hpp"

namespace r4d::fusion {

namespace detail {
// Fixed weights (no parameters): fused = sum_p w_p pair_p.
class FixedWeights {
public:
    void setup(const SetupInfo&, Rng&) {}
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}
    const Matrix& weights() const { return w_; }
    void backward(const Matrix& d_fused, nn::PairGrads& d_pairs) {
        nn::weighted_sum_backward(pairs_, w_, sets_, d_fused, d_pairs, d_w_);
    }

protected:
    const Matrix& pool(const nn::PairRows& pairs, const nn::Sets& sets) {
        pairs_ = pairs;
        sets_ = sets;
        nn::weighted_sum(pairs, w_, sets, fused_);
        return fused_;
    }
    Matrix w_;

private:
    nn::PairRows pairs_;
    nn::Sets sets_;
    Matrix fused_, d_w_;
};
}  // namespace detail

class Mean : public detail::FixedWeights {
public:
    static std::string signature() { return "Mean"; }
    const Matrix& forward(const nn::PairRows& pairs, const nn::Sets& sets) {
        w_.resize(pairs.rows(), 1);
        for (Eigen::Index s = 0; s < sets.count(); ++s)
            w_.middleRows(sets.begin(s), sets.size(s)).setConstant(1.0f / static_cast<float>(sets.size(s)));
        return pool(pairs, sets);
    }
};

class Nearest : public detail::FixedWeights {
public:
    static std::string signature() { return "Nearest"; }
    const Matrix& forward(const nn::PairRows& pairs, const nn::Sets& sets) {
        w_.setZero(pairs.rows(), 1);
        for (Eigen::Index s = 0; s < sets.count(); ++s)
            if (sets.size(s) > 0) w_(sets.begin(s), 0) = 1.0f;
        return pool(pairs, sets);
    }
};

template <int L = 2, int Hidden = 64>
class Attention {
    static_assert(L >= 1 && Hidden > 0);

public:
    static std::string signature() {
        return "Attention<" + std::to_string(L) + "," + std::to_string(Hidden) + ">";
    }
    // The first layer reads whole pairs: info.pair_width.
    void setup(const SetupInfo& info, Rng& rng) {
        require(info.pair_width > 0, "fusion::Attention", "needs pairs (pair_width is 0): give the estimator edges");
        for (int l = 0; l < L; ++l) {
            auto& layer = layers_[static_cast<std::size_t>(l)];
            layer.linear = nn::Linear(l == 0 ? info.pair_width : 2 * Hidden, Hidden, rng);
            layer.norm = nn::LayerNorm(Hidden);
        }
        score_ = nn::Linear(2 * Hidden, 1, rng);
    }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        for (int l = 0; l < L; ++l) {
            const std::string p = nn::join(prefix, "subgraph." + std::to_string(l));
            layers_[static_cast<std::size_t>(l)].linear.visit_parameters(f, nn::join(p, "linear"));
            layers_[static_cast<std::size_t>(l)].norm.visit_parameters(f, nn::join(p, "norm"));
        }
        score_.visit_parameters(f, nn::join(prefix, "score"));
    }

    const Matrix& weights() const { return softmax_out_; }

    const Matrix& forward(const nn::PairRows& pairs, const nn::Sets& sets) {
        pairs_ = pairs;
        sets_ = sets;
        pair_set_.resize(static_cast<std::size_t>(pairs.rows()));
        for (Eigen::Index s = 0; s < sets.count(); ++s)
            for (Eigen::Index i = sets.begin(s); i < sets.begin(s + 1); ++i) pair_set_[static_cast<std::size_t>(i)] = s;
        const Matrix* x = nullptr;
        for (std::size_t l = 0; l < layers_.size(); ++l) {
            auto& layer = layers_[l];
            const Matrix& z = l == 0 ? first_input_.forward(layer.linear, pairs) : layer.linear.forward(*x);
            const Matrix& h = layer.relu.forward(layer.norm.forward(z));
            const Matrix& pooled = layer.pool.forward(h, sets);
            layer.out.resize(h.rows(), 2 * Hidden);
            layer.out.leftCols(Hidden) = h;
            for (Eigen::Index i = 0; i < h.rows(); ++i)
                layer.out.row(i).rightCols(Hidden) = pooled.row(pair_set_[static_cast<std::size_t>(i)]);
            x = &layer.out;
        }
        softmax_out_ = softmax_.forward(score_.forward(*x), sets);
        nn::weighted_sum(pairs, softmax_out_, sets, fused_);
        return fused_;
    }

    void backward(const Matrix& d_fused, nn::PairGrads& d_pairs) {
        nn::weighted_sum_backward(pairs_, softmax_out_, sets_, d_fused, d_pairs, d_weights_);
        const Matrix* d = &score_.backward(softmax_.backward(d_weights_));
        for (std::size_t l = layers_.size(); l-- > 0;) {
            auto& layer = layers_[l];
            // out = [h | pooled(set of row)]: the pooled half's gradient sums over the set's rows.
            d_pooled_.setZero(sets_.count(), Hidden);
            for (Eigen::Index i = 0; i < d->rows(); ++i)
                d_pooled_.row(pair_set_[static_cast<std::size_t>(i)]) += d->row(i).rightCols(Hidden);
            d_h_ = d->leftCols(Hidden);
            d_h_ += layer.pool.backward(d_pooled_);
            const Matrix& dz = layer.norm.backward(layer.relu.backward(d_h_));
            if (l > 0) d = &layer.linear.backward(dz);
            else first_input_.backward(layer.linear, dz, d_pairs);
        }
    }

private:
    struct Layer {
        nn::Linear linear;
        nn::LayerNorm norm;
        nn::ReLU relu;
        nn::MeanPool pool;
        Matrix out;
    };
    std::array<Layer, L> layers_;
    nn::PairProduct first_input_;  // layer 0's Linear on the pair blocks
    nn::Linear score_;
    nn::SetSoftmax softmax_;
    nn::PairRows pairs_;
    nn::Sets sets_;
    std::vector<Eigen::Index> pair_set_;
    Matrix softmax_out_, fused_, d_weights_, d_pooled_, d_h_;
};

}  // namespace r4d::fusion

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
// Fixed weights (no parameters): fused = sum_p w_p pair_p, with the weights Rule::fill gives.
template <class Rule>
class FixedWeights {
public:
    static std::string signature() { return Rule::name; }
    void setup(const SetupInfo&, Rng&) {}
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    const Matrix& forward(const nn::PairRows& pairs, const nn::Sets& sets) {
        pairs_ = pairs;
        sets_ = sets;
        return infer(pairs, sets, w_, fused_);
    }
    const Matrix& weights() const { return w_; }
    void backward(const Matrix& d_fused, nn::PairGrads& d_pairs) {
        nn::weighted_sum_backward(pairs_, w_, sets_, d_fused, d_pairs, d_w_);
    }

    using Scratch = Matrix;  // the fused rows
    const Matrix& infer(const nn::PairRows& pairs, const nn::Sets& sets, Matrix& weights, Matrix& fused) const {
        Rule::fill(sets, pairs.rows(), weights);
        nn::weighted_sum(pairs, weights, sets, fused);
        return fused;
    }

private:
    nn::PairRows pairs_;
    nn::Sets sets_;
    Matrix w_, fused_, d_w_;
};

struct MeanRule {
    static constexpr const char* name = "Mean";
    static void fill(const nn::Sets& sets, Eigen::Index pairs, Matrix& w) {
        resize(w, pairs, 1);
        for (Eigen::Index s = 0; s < sets.count(); ++s)
            w.middleRows(sets.begin(s), sets.size(s)).setConstant(1.0f / static_cast<float>(sets.size(s)));
    }
};
struct NearestRule {
    static constexpr const char* name = "Nearest";
    static void fill(const nn::Sets& sets, Eigen::Index pairs, Matrix& w) {
        set_zero(w, pairs, 1);
        for (Eigen::Index s = 0; s < sets.count(); ++s)
            if (sets.size(s) > 0) w(sets.begin(s), 0) = 1.0f;
    }
};
}  // namespace detail

// Every pair of a target weighs 1/n (R4D-NA).
using Mean = detail::FixedWeights<detail::MeanRule>;
// The first pair of each target, its nearest reference (R4D-One-Ref).
using Nearest = detail::FixedWeights<detail::NearestRule>;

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
        set_of_pairs(sets, pairs.rows(), pair_set_);
        const Matrix* x = nullptr;
        for (std::size_t l = 0; l < layers_.size(); ++l) {
            auto& layer = layers_[l];
            const Matrix& z = l == 0 ? first_input_.forward(layer.linear, pairs) : layer.linear.forward(*x);
            const Matrix& h = layer.relu.forward(layer.norm.forward(z));
            concat_pooled(h, layer.pool.forward(h, sets), pair_set_, layer.out);
            x = &layer.out;
        }
        assign(softmax_out_, softmax_.forward(score_.forward(*x), sets));
        nn::weighted_sum(pairs, softmax_out_, sets, fused_);
        return fused_;
    }

    // The per-call buffers of infer: one per thread that runs the policy.
    struct Scratch {
        struct Layer {
            nn::PairProduct::Scratch first;
            nn::Linear::Scratch linear;
            nn::LayerNorm::Scratch norm;
            Matrix h, pooled, out;
        };
        std::array<Layer, L> layers;
        nn::Linear::Scratch score;
        std::vector<Eigen::Index> pair_set;
        Matrix fused;
    };
    // forward without caching, const (thread-safe with one Scratch per thread): the weights into
    // `weights`, the fused rows returned (s.fused).
    const Matrix& infer(const nn::PairRows& pairs, const nn::Sets& sets, Matrix& weights, Scratch& s) const {
        set_of_pairs(sets, pairs.rows(), s.pair_set);
        const Matrix* x = nullptr;
        for (std::size_t l = 0; l < layers_.size(); ++l) {
            const auto& layer = layers_[l];
            auto& ls = s.layers[l];
            const Matrix& z = l == 0 ? nn::PairProduct::infer(layer.linear, pairs, ls.first) : layer.linear.infer(*x, ls.linear);
            const Matrix& h = layer.relu.infer(layer.norm.infer(z, ls.norm), ls.h);
            concat_pooled(h, layer.pool.infer(h, sets, ls.pooled), s.pair_set, ls.out);
            x = &ls.out;
        }
        softmax_.infer(score_.infer(*x, s.score), sets, weights);
        nn::weighted_sum(pairs, weights, sets, s.fused);
        return s.fused;
    }

    void backward(const Matrix& d_fused, nn::PairGrads& d_pairs) {
        nn::weighted_sum_backward(pairs_, softmax_out_, sets_, d_fused, d_pairs, d_weights_);
        const Matrix* d = &score_.backward(softmax_.backward(d_weights_));
        for (std::size_t l = layers_.size(); l-- > 0;) {
            auto& layer = layers_[l];
            // out = [h | pooled(set of row)]: the pooled half's gradient sums over the set's rows.
            set_zero(d_pooled_, sets_.count(), Hidden);
            for (Eigen::Index i = 0; i < d->rows(); ++i)
                d_pooled_.row(pair_set_[static_cast<std::size_t>(i)]) += d->row(i).rightCols(Hidden);
            assign(d_h_, d->leftCols(Hidden));
            d_h_ += layer.pool.backward(d_pooled_);
            const Matrix& dz = layer.norm.backward(layer.relu.backward(d_h_));
            if (l > 0) d = &layer.linear.backward(dz);
            else first_input_.backward(layer.linear, dz, d_pairs);
        }
    }

private:
    static void set_of_pairs(const nn::Sets& sets, Eigen::Index pairs, std::vector<Eigen::Index>& set_of) {
        set_of.resize(static_cast<std::size_t>(pairs));
        for (Eigen::Index s = 0; s < sets.count(); ++s)
            for (Eigen::Index i = sets.begin(s); i < sets.begin(s + 1); ++i) set_of[static_cast<std::size_t>(i)] = s;
    }
    // out = [h | the pooled row of each row's set] (VectorNet's global-local embedding).
    static void concat_pooled(const Matrix& h, const Matrix& pooled, const std::vector<Eigen::Index>& set_of, Matrix& out) {
        resize(out, h.rows(), 2 * Hidden);
        out.leftCols(Hidden) = h;
        for (Eigen::Index i = 0; i < h.rows(); ++i) out.row(i).rightCols(Hidden) = pooled.row(set_of[static_cast<std::size_t>(i)]);
    }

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

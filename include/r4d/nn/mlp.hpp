#pragma once
// MLP: a stack of blocks Linear -> LayerNorm -> Activation (ReLU by default; the paper's
// geo-distance MLP is three such blocks). widths = {in, h1, ..., out} gives widths.size() - 1
// blocks. Options: no LayerNorm (e.g. DisNet: MLP<SELU> with norm = false), and a last block that
// is a bare Linear (last_activation = false: no norm, no activation), for regression outputs.
//
// Parameter names (the PyTorch mirror copies them: an nn.ModuleList `layers` of blocks with
// submodules `linear` and `norm`):
//   layers.<i>.linear.weight, layers.<i>.linear.bias, layers.<i>.norm.weight, layers.<i>.norm.bias
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/activation.hpp"
#include "r4d/nn/layer_norm.hpp"
#include "r4d/nn/linear.hpp"
#include "r4d/nn/pair_rows.hpp"

namespace r4d::nn {

struct MLPOptions {
    bool norm = true;             // LayerNorm after each Linear
    bool last_activation = true;  // false: the last block is a bare Linear
    float norm_eps = 1e-5f;
};

template <class Activation = ReLU>
class MLP {
public:
    struct Block {
        Linear linear;
        std::optional<LayerNorm> norm;
        std::optional<Activation> activation;
    };

    MLP() = default;
    // Linear layers get PyTorch's default initialisation from rng, in block order.
    MLP(const std::vector<Eigen::Index>& widths, Rng& rng, MLPOptions options = {}) : options_(options) {
        require(widths.size() >= 2, "nn::MLP", "widths need at least {in, out}, got ", widths.size(), " value(s)");
        for (std::size_t i = 0; i + 1 < widths.size(); ++i) {
            Block b{Linear(widths[i], widths[i + 1], rng), std::nullopt, std::nullopt};
            const bool last = i + 2 == widths.size();
            if (!last || options.last_activation) {
                if (options.norm) b.norm.emplace(widths[i + 1], options.norm_eps);
                b.activation.emplace();
            }
            blocks_.push_back(std::move(b));
        }
    }

    Eigen::Index in_features() const { return blocks_.front().linear.in_features(); }
    Eigen::Index out_features() const { return blocks_.back().linear.out_features(); }
    std::vector<Block>& blocks() { return blocks_; }
    const std::vector<Block>& blocks() const { return blocks_; }

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        for (std::size_t i = 0; i < blocks_.size(); ++i) {
            const std::string p = join(prefix, "layers." + std::to_string(i));
            blocks_[i].linear.visit_parameters(f, join(p, "linear"));
            if (blocks_[i].norm) blocks_[i].norm->visit_parameters(f, join(p, "norm"));
        }
    }

    const Matrix& forward(const Matrix& x) {
        require(!blocks_.empty(), "nn::MLP::forward", "empty MLP");
        return forward_after_first_linear(blocks_.front().linear.forward(x));
    }
    // The same network on pairs: the first Linear runs as a PairProduct (see pair_rows.hpp).
    const Matrix& forward(const PairRows& x) {
        require(!blocks_.empty(), "nn::MLP::forward", "empty MLP");
        return forward_after_first_linear(pair_input_.forward(blocks_.front().linear, x));
    }

    const Matrix& backward(const Matrix& dy) {
        require(!blocks_.empty(), "nn::MLP::backward", "empty MLP");
        return blocks_.front().linear.backward(backward_to_first_linear(dy));
    }
    // Backward of forward(PairRows): accumulates the pairs' gradient into dx (reset on those pairs).
    void backward(const Matrix& dy, PairGrads& dx) {
        require(!blocks_.empty(), "nn::MLP::backward", "empty MLP");
        pair_input_.backward(blocks_.front().linear, backward_to_first_linear(dy), dx);
    }

    // The per-call buffers of infer: one per thread that runs the network.
    struct Scratch {
        std::vector<Linear::Scratch> linear;
        std::vector<LayerNorm::Scratch> norm;
        std::vector<typename Activation::Scratch> activation;
        PairProduct::Scratch pairs;
    };
    // forward without caching, const (thread-safe with one Scratch per thread).
    const Matrix& infer(const Matrix& x, Scratch& s) const {
        require(!blocks_.empty(), "nn::MLP::forward", "empty MLP");
        size(s);
        return infer_after_first_linear(blocks_.front().linear.infer(x, s.linear.front()), s);
    }
    const Matrix& infer(const PairRows& x, Scratch& s) const {
        require(!blocks_.empty(), "nn::MLP::forward", "empty MLP");
        size(s);
        return infer_after_first_linear(PairProduct::infer(blocks_.front().linear, x, s.pairs), s);
    }

private:
    void size(Scratch& s) const {
        s.linear.resize(blocks_.size());
        s.norm.resize(blocks_.size());
        s.activation.resize(blocks_.size());
    }
    const Matrix& infer_after_first_linear(const Matrix& first, Scratch& s) const {
        const Matrix* h = &first;
        for (std::size_t i = 0; i < blocks_.size(); ++i) {
            const auto& b = blocks_[i];
            if (i > 0) h = &b.linear.infer(*h, s.linear[i]);
            if (b.norm) h = &b.norm->infer(*h, s.norm[i]);
            if (b.activation) h = &b.activation->infer(*h, s.activation[i]);
        }
        return *h;
    }
    // Everything after the first block's Linear, from that Linear's output.
    const Matrix& forward_after_first_linear(const Matrix& first) {
        const Matrix* h = &first;
        for (std::size_t i = 0; i < blocks_.size(); ++i) {
            auto& b = blocks_[i];
            if (i > 0) h = &b.linear.forward(*h, Keep::reference);  // the last block's rows: ours, until backward
            if (b.norm) h = &b.norm->forward(*h);
            if (b.activation) h = &b.activation->forward(*h);
        }
        return *h;
    }
    // The gradient at the first block's Linear output.
    const Matrix& backward_to_first_linear(const Matrix& dy) {
        const Matrix* g = &dy;
        for (std::size_t i = blocks_.size(); i-- > 0;) {
            auto& b = blocks_[i];
            if (b.activation) g = &b.activation->backward(*g);
            if (b.norm) g = &b.norm->backward(*g);
            if (i > 0) g = &b.linear.backward(*g);
        }
        return *g;
    }

    MLPOptions options_;
    std::vector<Block> blocks_;
    PairProduct pair_input_;
};

}  // namespace r4d::nn

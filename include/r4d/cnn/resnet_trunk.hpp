#pragma once
// ResNet 18/34/50/101/152 trunks with torchvision's structure and state-dict names, on
// channels-last maps.
//
//   conv1 (7x7/2) - bn1 - relu - maxpool (3x3/2)        stage 0 "stem",   stride 4
//   layer1 .. layer4 of BasicBlocks or Bottlenecks      stages 1-4,       strides 4, 8, 16, 32
//
// Names match torchvision's ResNet state dict (`conv1.weight`, `bn1.running_mean`,
// `layer1.0.conv1.weight`, `layer2.0.downsample.0.weight`, `layer2.0.downsample.1.running_var`);
// the trunk stops after `last_stage` (the paper: ResNet-50 layer3, stride 16, 1024 channels), so
// a torchvision file also holds tensors of later stages and `fc.*`, which a loader must be told to
// ignore. Bottleneck strides on its 3x3 conv (torchvision's "v1.5"). `width` scales every
// channel count (base width round(64 * width)), for small trunks that train on 2 cores.
//
// Input: {N, H, W, in_channels} images with values in [0, 1]. With normalize_input, the RGB
// channels are normalised with ImageNet's mean and std as torchvision's pretrained models
// expect, and every further channel (e.g. a LiDAR depth image in metres, 0 = no return) is
// divided by depth_scale (80 m by default, so typical depths land in [0, ~1] and "no return"
// stays 0).
//
// Modes:
//   train(true)   BatchNorm uses batch statistics and updates running averages (or, with
//                 frozen_batchnorm, running statistics with its weight and bias frozen, as
//                 torchvision's FrozenBatchNorm2d); every layer keeps what backward needs, as
//                 references to the trunk's own maps (Keep::reference), not copies.
//   train(false)  evaluation fast path: each BatchNorm is folded into its convolution (bias,
//                 ReLU and the residual add fused into the GEMM's output pass); nothing is cached.
//                 The fold is redone on every forward (it reads the weights once, ~1-2 % of a
//                 forward at KITTI size), so changed or loaded weights can never be stale.
// A new trunk is in evaluation mode, initialised as torchvision does (kaiming normal fan_out
// convolutions, BatchNorm weight 1 and bias 0) from Rng(config.seed).
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "r4d/cnn/batchnorm.hpp"
#include "r4d/cnn/conv2d.hpp"
#include "r4d/cnn/onednn_plan.hpp"
#include "r4d/cnn/pooling.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/linear.hpp"
#include "r4d/nn/onednn.hpp"

namespace r4d::cnn {

struct ResNetConfig {
    int in_channels = 3;
    double width = 1.0;            // channel multiplier: base width round(64 * width)
    int last_stage = 3;            // 0: stem (after the max pool), 1..4: layer1..layer4
    bool normalize_input = true;   // ImageNet mean/std on RGB, / depth_scale on further channels
    float depth_scale = 80.0f;     // divisor of the channels beyond RGB (metres for LiDAR depth)
    bool frozen_batchnorm = false; // training keeps BatchNorm in evaluation mode, frozen
    bool input_gradient = false;   // backward also returns dL/d(input image)
    std::uint64_t seed = 0;        // initialisation
};

inline constexpr std::array<float, 3> imagenet_mean{0.485f, 0.456f, 0.406f};
inline constexpr std::array<float, 3> imagenet_std{0.229f, 0.224f, 0.225f};

// A convolution and the BatchNorm that follows it.
template <class = void>  // lazy: compiled only in the units that use it
struct BasicConvBn {
    Conv2d conv;
    BatchNorm2d bn;

    BasicConvBn(int in, int out, int kernel, int stride)
        : conv(in, out, kernel, {.stride = stride, .padding = kernel / 2}), bn(out) {}

    void train(bool on, bool frozen_bn) {
        conv.train(on);
        bn.train(on && !frozen_bn);
    }

#ifdef R4D_HAVE_ONEDNN
    // The convolution with the BatchNorm's evaluation affine folded into weight and bias.
    onednn::FoldedConv folded() const {
        const Vector scale = bn.eval_scale(), shift = bn.eval_shift();
        const auto& o = conv.options();
        onednn::FoldedConv f{conv.in_channels(), conv.out_channels(), conv.kernel(), o.stride, o.padding, o.dilation,
                             {}, {}};
        const Eigen::Index depth = conv.weight.value.cols();
        f.weight.resize(std::size_t(conv.weight.value.size()));
        f.bias.resize(std::size_t(f.cout));
        for (int co = 0; co < f.cout; ++co) {
            for (Eigen::Index i = 0; i < depth; ++i)
                f.weight[std::size_t(co * depth + i)] = conv.weight.value(co, i) * scale(co);
            f.bias[std::size_t(co)] = (conv.has_bias() ? conv.bias.value(0, co) * scale(co) : 0.0f) + shift(co);
        }
        return f;
    }
#endif
};
using ConvBn = BasicConvBn<>;

// A residual block: a main path of ConvBn units (ReLU between them), an optional downsample
// ConvBn on the shortcut, then relu(main + shortcut). BasicBlock and Bottleneck choose the path.
template <class = void>  // lazy: compiled only in the units that use it
class BasicResidualBlock {
public:
    // Main path units as (out channels, kernel, stride); `out` is the block's output width.
    struct Unit {
        int out, kernel, stride;
    };

    BasicResidualBlock(int in, const std::vector<Unit>& path, int stride) {
        int c = in;
        for (const Unit& u : path) {
            path_.emplace_back(c, u.out, u.kernel, u.stride);
            c = u.out;
        }
        if (stride != 1 || in != c) downsample_.emplace(in, c, 1, stride);
        out_channels_ = c;
    }

    int out_channels() const { return out_channels_; }

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        for (std::size_t i = 0; i < path_.size(); ++i) {
            path_[i].conv.visit_parameters(f, nn::join(prefix, "conv" + std::to_string(i + 1)));
            path_[i].bn.visit_parameters(f, nn::join(prefix, "bn" + std::to_string(i + 1)));
        }
        if (downsample_) {
            downsample_->conv.visit_parameters(f, nn::join(prefix, "downsample.0"));
            downsample_->bn.visit_parameters(f, nn::join(prefix, "downsample.1"));
        }
    }

    template <class F>
    void for_each_unit(F&& f) {
        for (auto& u : path_) f(u);
        if (downsample_) f(*downsample_);
    }

    void train(bool on, bool frozen_bn) {
        training_ = on;
        for_each_unit([&](ConvBn& u) { u.train(on, frozen_bn); });
    }

    // Training keeps what backward needs: references to the block's own maps, and to x or a copy
    // of it (keep: Keep::reference where x stays alive and unchanged until backward).
    const Tensor4& forward(const Tensor4& x, Keep keep = Keep::copy) {
        if (!training_) return forward_folded(x);
        const auto unit = [](ConvBn& u, const Tensor4& in, Keep k, bool relu) -> const Tensor4& {
            return u.bn.forward(u.conv.forward(in, {}, k), relu, Keep::reference);
        };
        const Tensor4* t = &x;
        for (std::size_t i = 0; i < path_.size(); ++i)
            t = &unit(path_[i], *t, i == 0 ? keep : Keep::reference, i + 1 < path_.size());
        const Tensor4& shortcut = downsample_ ? unit(*downsample_, x, keep, false) : x;
        add_maps(*t, shortcut, out_, true);
        return out_;
    }

    const Tensor4& backward(const Tensor4& grad_out) {
        require(training_, "ResidualBlock::backward", "needs a forward in training mode");
        relu_backward(grad_out, out_, grad_sum_);
        const Tensor4* g = &grad_sum_;
        for (std::size_t i = path_.size(); i-- > 0;) g = &path_[i].conv.backward(path_[i].bn.backward(*g));
        const Tensor4& shortcut = downsample_ ? downsample_->conv.backward(downsample_->bn.backward(grad_sum_)) : grad_sum_;
        add_maps(*g, shortcut, dx_);
        return dx_;
    }

    // The evaluation forward with every fold and buffer in the caller's scratch: const.
    struct Scratch {
        std::vector<Conv2d::Scratch> path;
        Conv2d::Scratch downsample;
    };
    const Tensor4& infer(const Tensor4& x, Scratch& s) const {
        s.path.resize(path_.size());
        for (std::size_t i = 0; i < path_.size(); ++i) path_[i].bn.fold_into(path_[i].conv, s.path[i]);
        if (downsample_) downsample_->bn.fold_into(downsample_->conv, s.downsample);
        const Tensor4* t = &x;
        for (std::size_t i = 0; i + 1 < path_.size(); ++i) t = &path_[i].conv.infer(*t, {.relu = true}, s.path[i]);
        const Tensor4& shortcut = downsample_ ? downsample_->conv.infer(x, {}, s.downsample) : x;
        return path_.back().conv.infer(*t, {.residual = &shortcut, .relu = true}, s.path.back());
    }

#ifdef R4D_HAVE_ONEDNN
    // The block added to a oneDNN plan on value x, with its convolutions' folded weights at
    // convs[0 ..] in for_each_unit's order; returns the output's value.
    int plan(onednn::Plan& p, int x, const onednn::FoldedConv* convs) const {
        int t = x;
        for (std::size_t i = 0; i + 1 < path_.size(); ++i) {
            const int next = p.conv(t, convs[i], true);
            if (t != x) p.release(t);
            t = next;
        }
        const int shortcut = downsample_ ? p.conv(x, convs[path_.size()], false) : x;  // x consumed when no downsample
        const int y = p.conv(t, convs[path_.size() - 1], true, shortcut);
        if (t != x) p.release(t);
        if (downsample_) p.release(x);
        return y;
    }
    std::size_t units() const { return path_.size() + (downsample_ ? 1 : 0); }
#endif

private:
    // BatchNorm folded into each convolution; ReLU and the residual add fused into the GEMM pass.
    const Tensor4& forward_folded(const Tensor4& x) {
        for_each_unit([](ConvBn& u) { u.bn.fold_into(u.conv); });
        const Tensor4* t = &x;
        for (std::size_t i = 0; i + 1 < path_.size(); ++i) t = &path_[i].conv.forward(*t, {.relu = true});
        const Tensor4& shortcut = downsample_ ? downsample_->conv.forward(x) : x;
        return path_.back().conv.forward(*t, {.residual = &shortcut, .relu = true});
    }

    std::vector<ConvBn> path_;
    std::optional<ConvBn> downsample_;
    int out_channels_ = 0;
    bool training_ = false;
    Tensor4 out_, grad_sum_, dx_;
};
using ResidualBlock = BasicResidualBlock<>;

// torchvision's BasicBlock: 3x3 (stride) - 3x3, expansion 1.
struct BasicBlock : ResidualBlock {
    static constexpr int expansion = 1;
    BasicBlock(int in, int planes, int stride) : ResidualBlock(in, {{planes, 3, stride}, {planes, 3, 1}}, stride) {}
};

// torchvision's Bottleneck (v1.5): 1x1 - 3x3 (stride) - 1x1 to 4 * planes.
struct Bottleneck : ResidualBlock {
    static constexpr int expansion = 4;
    Bottleneck(int in, int planes, int stride)
        : ResidualBlock(in, {{planes, 1, 1}, {planes, 3, stride}, {planes * 4, 1, 1}}, stride) {}
};

template <class Block>
class ResNetTrunk {
public:
    ResNetTrunk(std::array<int, 4> blocks, ResNetConfig config = {})
        : cfg_(config), base_(std::max(1, int(std::lround(64.0 * config.width)))),
          stem_(config.in_channels, base_, 7, 2), maxpool_(3, 2, 1) {
        require(config.last_stage >= 0 && config.last_stage <= 4, "ResNet", "last_stage ", config.last_stage,
                " is not one of 0 (stem) .. 4 (layer4)");
        require(config.in_channels > 0 && config.width > 0 && config.depth_scale > 0, "ResNet",
                "invalid configuration: in_channels ", config.in_channels, ", width ", config.width,
                ", depth_scale ", config.depth_scale);
        int in = base_;
        channels_[0] = base_;
        for (int s = 0; s < config.last_stage; ++s) {
            auto& layer = layers_.emplace_back();
            const int planes = base_ << s;
            for (int b = 0; b < blocks[std::size_t(s)]; ++b) {
                layer.emplace_back(in, planes, b == 0 && s > 0 ? 2 : 1);
                in = planes * Block::expansion;
            }
            channels_[std::size_t(s) + 1] = in;
        }
        Rng rng(config.seed);
        visit_units([&](ConvBn& u) { u.conv.init_kaiming(rng); });
        train(false);
    }

    const ResNetConfig& config() const { return cfg_; }
    int out_channels() const { return channels_[std::size_t(cfg_.last_stage)]; }
    int stride() const { return cfg_.last_stage <= 1 ? 4 : 4 << (cfg_.last_stage - 1); }
    int stage_channels(int s) const { return channels_.at(std::size_t(s)); }
    bool training() const { return training_; }

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        stem_.conv.visit_parameters(f, nn::join(prefix, "conv1"));
        stem_.bn.visit_parameters(f, nn::join(prefix, "bn1"));
        for (std::size_t s = 0; s < layers_.size(); ++s)
            for (std::size_t b = 0; b < layers_[s].size(); ++b)
                layers_[s][b].visit_parameters(f, nn::join(prefix, "layer" + std::to_string(s + 1) + "." + std::to_string(b)));
    }

    void train(bool on) {
        training_ = on;
        stem_.train(on, cfg_.frozen_batchnorm);
        maxpool_.train(on);
        for (auto& layer : layers_)
            for (auto& block : layer) block.train(on, cfg_.frozen_batchnorm);
        const bool freeze = cfg_.frozen_batchnorm;
        visit_units([&](ConvBn& u) {
            u.bn.weight.frozen = freeze;
            u.bn.bias.frozen = freeze;
            if (on) u.conv.unfold();
        });
    }

    // The code of every convolution's training forward and backward (Conv2d::set_engine):
    // r4d's own (the reference) or oneDNN's primitives, in fp32 or (oneDNN) bf16. BatchNorm, ReLU
    // and pooling stay r4d's, in fp32.
    void set_training_engine(nn::Engine e, nn::Precision p = nn::Precision::fp32) {
        visit_units([&](ConvBn& u) { u.conv.set_engine(e, p); });
    }
    nn::Engine training_engine() const { return stem_.conv.engine(); }

    // Runs the trunk to last_stage; returns its map. Every stage's map stays readable by stage().
    const Tensor4& forward(const Tensor4& x) {
        require(x.shape(3) == std::size_t(cfg_.in_channels), "ResNet::forward", "input ", shape_string(x), " has ",
                x.shape(3), " channels, the trunk expects ", cfg_.in_channels);
        const Tensor4* t = &x;
        for (int s = 0; s <= cfg_.last_stage; ++s) t = &forward_stage(s, *t);
        return *t;
    }

    // Runs stage s alone on the map of stage s - 1 (stage 0: the image); forward() chains them.
    const Tensor4& forward_stage(int s, const Tensor4& x) {
        require(s >= 0 && s <= cfg_.last_stage, "ResNet::forward_stage", "stage ", s, " not built (last_stage ",
                cfg_.last_stage, ")");
        const Tensor4* t = &x;
        if (s == 0) {
            normalize(x, normalized_, offset_, scale_);
            if (training_) {
                t = &stem_.bn.forward(stem_.conv.forward(normalized_, {}, Keep::reference), true, Keep::reference);
            } else {
                stem_.bn.fold_into(stem_.conv);
                t = &stem_.conv.forward(normalized_, {.relu = true});
            }
            t = &maxpool_.forward(*t);
        } else {
            // The trunk's own maps stay until backward; another caller's input is copied.
            Keep keep = &x == stages_[std::size_t(s) - 1] ? Keep::reference : Keep::copy;
            for (auto& block : layers_[std::size_t(s) - 1]) {
                t = &block.forward(*t, keep);
                keep = Keep::reference;
            }
        }
        return *(stages_[std::size_t(s)] = t);
    }

    // The engine and precision of infer(): Engine::reference in fp32 (the default and the
    // reference), or oneDNN in fp32 or bf16 (bf16 always takes oneDNN). The oneDNN paths fold every
    // BatchNorm into its convolution HERE, from the current weights: after changing them (loading,
    // training) call it again, or infer keeps the old ones (the Estimator does this itself). Where
    // the build lacks oneDNN, or the CPU bf16 (onednn::bf16_supported), the request falls back to
    // the reference in fp32. Returns the precision now in effect; engine() tells the engine.
    nn::Precision set_weight_precision(nn::Precision p, nn::Engine e = nn::Engine::reference) {
        folded_.reset();
#ifdef R4D_HAVE_ONEDNN
        const bool bf16 = p == nn::Precision::bf16 && onednn::bf16_supported();
        if (bf16 || (p == nn::Precision::fp32 && e == nn::Engine::onednn)) {
            auto f = std::make_shared<Folded>();
            f->bf16 = bf16;
            visit_units([&](ConvBn& u) { f->convs.push_back(std::as_const(u).folded()); });
            folded_ = std::move(f);
        }
#endif
        return weight_precision();
    }
    nn::Precision weight_precision() const {
#ifdef R4D_HAVE_ONEDNN
        if (folded_ && folded_->bf16) return nn::Precision::bf16;
#endif
        return nn::Precision::fp32;
    }
    nn::Engine engine() const { return folded_ ? nn::Engine::onednn : nn::Engine::reference; }

    // The per-call buffers of infer: one per thread that runs the trunk.
    struct Scratch {
        std::vector<float> offset, scale;
        Tensor4 normalized, pooled;
        Conv2d::Scratch stem;
        std::vector<std::vector<ResidualBlock::Scratch>> layers;
#ifdef R4D_HAVE_ONEDNN
        // oneDNN: the plan for one input shape and thread count, made from one set of folded weights.
        std::shared_ptr<onednn::Plan> plan;
        std::shared_ptr<const void> plan_weights;
        std::array<std::size_t, 4> plan_shape{};
        Tensor4 out;
#endif
    };
    // The evaluation forward (BatchNorm folded, as train(false) runs it) whatever the trunk's mode,
    // caching nothing: const, thread-safe with one Scratch per thread. Returns the final map.
    const Tensor4& infer(const Tensor4& x, Scratch& s) const {
        require(x.shape(3) == std::size_t(cfg_.in_channels), "ResNet::forward", "input ", shape_string(x), " has ",
                x.shape(3), " channels, the trunk expects ", cfg_.in_channels);
        normalize(x, s.normalized, s.offset, s.scale);
#ifdef R4D_HAVE_ONEDNN
        if (folded_) {
            try {
                if (!s.plan || s.plan_weights != folded_ || s.plan_shape != x.shape() ||
                    s.plan->threads() != nn::threads()) {
                    s.plan.reset();
                    s.plan = make_plan(x);
                    s.plan_weights = folded_;
                    s.plan_shape = x.shape();
                }
                return s.plan->run(s.normalized, s.out);
            } catch (const dnnl::error& e) {  // oneDNN's own refusal, said as r4d's
                s.plan.reset();
                throw Error("ResNet::infer (oneDNN)", r4d::detail::concat("input ", shape_string(x), ": ", e.what()));
            }
        }
#endif
        stem_.bn.fold_into(stem_.conv, s.stem);
        const Tensor4* t = &maxpool_.infer(stem_.conv.infer(s.normalized, {.relu = true}, s.stem), s.pooled);
        s.layers.resize(layers_.size());
        for (std::size_t l = 0; l < layers_.size(); ++l) {
            s.layers[l].resize(layers_[l].size());
            for (std::size_t b = 0; b < layers_[l].size(); ++b) t = &layers_[l][b].infer(*t, s.layers[l][b]);
        }
        return *t;
    }

    // Floating-point operations (2 per multiply-add) of the convolutions of stage s in the last
    // forward; all stages for s < 0.
    double last_forward_flops(int s = -1) {
        double f = (s <= 0) ? stem_.conv.last_forward_flops() : 0.0;
        for (std::size_t i = 0; i < layers_.size(); ++i)
            if (s < 0 || s == int(i) + 1)
                for (auto& block : layers_[i]) block.for_each_unit([&](ConvBn& u) { f += u.conv.last_forward_flops(); });
        return f;
    }

    // The map of stage s (0 = stem, .. last_stage) from the last forward.
    const Tensor4& stage(int s) const {
        require(s >= 0 && s <= cfg_.last_stage && stages_[std::size_t(s)], "ResNet::stage", "stage ", s,
                " not computed (last_stage ", cfg_.last_stage, ")");
        return *stages_[std::size_t(s)];
    }

    // Backpropagates dL/d(final map); accumulates parameter gradients. Returns dL/d(input image)
    // when config.input_gradient is set, else an empty tensor.
    const Tensor4& backward(const Tensor4& grad_out) {
        require(training_, "ResNet::backward", "needs a forward in training mode (train(true))");
        const Tensor4* g = &grad_out;
        for (std::size_t s = layers_.size(); s-- > 0;)
            for (std::size_t b = layers_[s].size(); b-- > 0;) g = &layers_[s][b].backward(*g);
        g = &stem_.conv.backward(stem_.bn.backward(maxpool_.backward(*g)), cfg_.input_gradient);
        dinput_.resize(g->shape());
        for (std::size_t i = 0; i < g->size(); ++i) dinput_.data()[i] = g->data()[i] * scale_[i % scale_.size()];  // scale_ repeats whole pixels
        return dinput_;
    }

private:
#ifdef R4D_HAVE_ONEDNN
    // A oneDNN plan of infer for x's shape, from the folded weights of set_weight_precision.
    std::shared_ptr<onednn::Plan> make_plan(const Tensor4& x) const {
        auto p = std::make_shared<onednn::Plan>(std::int64_t(x.shape(0)), std::int64_t(x.shape(1)),
                                                std::int64_t(x.shape(2)), std::int64_t(x.shape(3)), folded_->bf16);
        const onednn::FoldedConv* conv = folded_->convs.data();
        int t = p->conv(onednn::Plan::input, *conv++, true);
        const int pooled = p->maxpool(t, maxpool_.kernel(), maxpool_.stride(), maxpool_.padding());
        p->release(t);
        t = pooled;
        for (const auto& layer : layers_)
            for (const auto& block : layer) {
                t = block.plan(*p, t, conv);
                conv += block.units();
            }
        p->finish(t);
        return p;
    }
    // Every convolution with its BatchNorm folded, in visit_units order (oneDNN's input).
    struct Folded {
        bool bf16 = false;
        std::vector<onednn::FoldedConv> convs;
    };
    std::shared_ptr<const Folded> folded_;
#else
    std::shared_ptr<const void> folded_;  // never set without oneDNN
#endif

    template <class F>
    void visit_units(F&& f) {
        f(stem_);
        for (auto& layer : layers_)
            for (auto& block : layer) block.for_each_unit(f);
    }

    // normalized = (x - offset) * scale per channel; checks that every value is finite. offset and
    // scale (the caller's buffers, so nothing is allocated after the first call) end up holding the
    // per-channel constants repeated over 17 pixels: 16 make a flat, vectorised span instead of a
    // modulo per value, one more lets a span start at any channel.
    void normalize(const Tensor4& x, Tensor4& normalized, std::vector<float>& offset, std::vector<float>& scale) const {
        const std::size_t c = x.shape(3);
        offset.assign(c, 0.0f);
        scale.assign(c, 1.0f);
        if (cfg_.normalize_input)
            for (std::size_t i = 0; i < c; ++i) {
                offset[i] = i < 3 ? imagenet_mean[i] : 0.0f;
                scale[i] = 1.0f / (i < 3 ? imagenet_std[i] : cfg_.depth_scale);
            }
        const std::size_t n = x.size();
        const float* in = x.data();
        const std::size_t span = 16 * c;
        offset.resize(span + c);
        scale.resize(span + c);
        for (std::size_t k = c; k < span + c; ++k) offset[k] = offset[k - c], scale[k] = scale[k - c];
        normalized.resize(x.shape());
        float* out = normalized.data();
        // Each span is checked while it is in cache (a separate pass read the image once more);
        // the error is raised after the loop, outside the threads.
        std::atomic<bool> finite = true;
        for_chunks(n, [&](std::size_t i0, std::size_t i1) {
            bool ok = true;
            for (std::size_t b = i0; b < i1; b += span) {
                const auto len = static_cast<Eigen::Index>(std::min(span, i1 - b));
                const std::size_t phase = b % c;
                const Eigen::Map<const Eigen::ArrayXf> v(in + b, len);
                ok &= (v - v).sum() == 0.0f;  // NaN where a value is not finite; a vectorised sum (all() is not)
                const Eigen::Map<const Eigen::ArrayXf> off(offset.data() + phase, len), mul(scale.data() + phase, len);
                Eigen::Map<Eigen::ArrayXf>(out + b, len) = (v - off) * mul;
            }
            if (!ok) finite = false;
        });
        if (!finite) {
            const std::size_t i = std::size_t(std::find_if(in, in + n, [](float v) { return !std::isfinite(v); }) - in);
            throw Error("ResNet::forward", r4d::detail::concat("non-finite input value at flat index ", i, " of ",
                                                          shape_string(x)));
        }
    }

    ResNetConfig cfg_;
    int base_;
    ConvBn stem_;  // conv1 (7x7/2, padding 3) and bn1
    MaxPool2d maxpool_;
    std::vector<std::vector<Block>> layers_;
    std::array<int, 5> channels_{};
    std::array<const Tensor4*, 5> stages_{};
    bool training_ = false;
    std::vector<float> offset_, scale_;
    Tensor4 normalized_, dinput_;
};

// torchvision's stage depths.
constexpr std::array<int, 4> resnet_layers(int depth) {
    switch (depth) {
        case 18: return {2, 2, 2, 2};
        case 34: return {3, 4, 6, 3};
        case 50: return {3, 4, 6, 3};
        case 101: return {3, 4, 23, 3};
        default: return {3, 8, 36, 3};  // 152
    }
}

}  // namespace r4d::cnn

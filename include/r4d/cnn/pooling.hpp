#pragma once
// ReLU and residual sums, MaxPool2d and adaptive average pooling on channels-last maps, with
// PyTorch's semantics.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include "r4d/cnn/conv2d.hpp"
#include "r4d/cnn/lanes.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/threads.hpp"

namespace r4d::cnn {

// The element-wise passes of a residual block's training, split over the calling thread's
// threads in fixed chunks (memory-bound: one pass each, nothing to reduce).
template <class F>
inline void for_chunks(std::size_t n, F&& f) {
    constexpr std::size_t chunk = std::size_t(1) << 14;
    nn::parallel_blocks(long((n + chunk - 1) / chunk), [&](long c) {
        f(std::size_t(c) * chunk, std::min(n, std::size_t(c + 1) * chunk));
    });
}

// out = a + b, or max(a + b, 0) with `relu` (a residual block's sum and its ReLU in one pass).
inline void add_maps(const Tensor4& a, const Tensor4& b, Tensor4& out, bool relu = false) {
    require(a.shape() == b.shape(), "ResNet", "cannot add ", shape_string(a), " and ", shape_string(b));
    out.resize(a.shape());
    const float *x = a.data(), *y = b.data();
    float* o = out.data();
    for_chunks(a.size(), [&](std::size_t i0, std::size_t i1) {
        if (relu)
            for (std::size_t i = i0; i < i1; ++i) o[i] = std::max(x[i] + y[i], 0.0f);
        else
            for (std::size_t i = i0; i < i1; ++i) o[i] = x[i] + y[i];
    });
}

// out = grad where the ReLU's output is positive, else 0.
inline void relu_backward(const Tensor4& grad, const Tensor4& relu_output, Tensor4& out) {
    require(grad.shape() == relu_output.shape(), "relu_backward", "gradient ", shape_string(grad),
            " vs output ", shape_string(relu_output));
    out.resize(grad.shape());
    const float *g = grad.data(), *y = relu_output.data();
    float* o = out.data();
    for_chunks(grad.size(), [&](std::size_t i0, std::size_t i1) {  // Eigen's select: vectorised
        const auto n = static_cast<Eigen::Index>(i1 - i0);
        Eigen::Map<Eigen::ArrayXf>(o + i0, n) = (Eigen::Map<const Eigen::ArrayXf>(y + i0, n) > 0.0f)
                                                    .select(Eigen::Map<const Eigen::ArrayXf>(g + i0, n), 0.0f);
    });
}

// MaxPool2d(kernel, stride, padding), ceil_mode false, no dilation; padding counts as -inf. Ties
// go to the first maximum in window order, as in PyTorch. Training records the argmax.
template <class = void>  // lazy: compiled only in the units that use it
class BasicMaxPool2d {
public:
    BasicMaxPool2d(int kernel = 3, int stride = 2, int padding = 1) : k_(kernel), s_(stride), p_(padding) {
        require(kernel > 0 && stride > 0 && padding >= 0 && 2 * padding <= kernel, "MaxPool2d",
                "invalid configuration: kernel ", kernel, ", stride ", stride, ", padding ", padding,
                " (padding must be at most half the kernel)");
    }

    void train(bool on) { training_ = on; }
    int kernel() const { return k_; }
    int stride() const { return s_; }
    int padding() const { return p_; }

    const Tensor4& forward(const Tensor4& x) {
        const std::int64_t n = x.shape(0), h = x.shape(1), w = x.shape(2), c = x.shape(3);
        const std::int64_t oh = window_output_size(h, k_, s_, p_, 1), ow = window_output_size(w, k_, s_, p_, 1);
        require(oh > 0 && ow > 0, "MaxPool2d::forward", "input ", shape_string(x), " smaller than the window");
        require(x.size() < std::size_t(std::numeric_limits<std::uint32_t>::max()), "MaxPool2d::forward",
                "input too large for 32-bit argmax indices");
        in_shape_ = x.shape();
        if (!training_) {
            argmax_.clear();
            return infer(x, out_);
        }
        out_.resize({std::size_t(n), std::size_t(oh), std::size_t(ow), std::size_t(c)});
        argmax_.resize(out_.size());
        float* y = out_.data();
        std::uint32_t* arg = argmax_.data();
        for (std::int64_t b = 0; b < n; ++b)
            for (std::int64_t oy = 0; oy < oh; ++oy)
                for (std::int64_t ox = 0; ox < ow; ++ox, y += c, arg += c) {
                    const Window win{b, h, w, c, std::max<std::int64_t>(0, oy * s_ - p_), std::min(h, oy * s_ - p_ + k_),
                                     std::max<std::int64_t>(0, ox * s_ - p_), std::min(w, ox * s_ - p_ + k_)};
                    lanes::for_lanes(int(c), [&]<class F, class D>(int c0, F, D) { window_max<F>(x.data(), win, c0, y, arg); });
                }
        return out_;
    }

    // The evaluation forward into the caller's buffer: const, nothing cached.
    const Tensor4& infer(const Tensor4& x, Tensor4& out) const {
        const std::int64_t n = x.shape(0), h = x.shape(1), w = x.shape(2), c = x.shape(3);
        const std::int64_t oh = window_output_size(h, k_, s_, p_, 1), ow = window_output_size(w, k_, s_, p_, 1);
        require(oh > 0 && ow > 0, "MaxPool2d::forward", "input ", shape_string(x), " smaller than the window");
        out.resize({std::size_t(n), std::size_t(oh), std::size_t(ow), std::size_t(c)});
        float* y = out.data();
        for (std::int64_t b = 0; b < n; ++b)
            for (std::int64_t oy = 0; oy < oh; ++oy)
                for (std::int64_t ox = 0; ox < ow; ++ox, y += c) {
                    std::fill(y, y + c, -std::numeric_limits<float>::infinity());
                    for (std::int64_t iy = std::max<std::int64_t>(0, oy * s_ - p_); iy < std::min(h, oy * s_ - p_ + k_); ++iy)
                        for (std::int64_t ix = std::max<std::int64_t>(0, ox * s_ - p_); ix < std::min(w, ox * s_ - p_ + k_);
                             ++ix) {
                            const float* v = x.data() + ((b * h + iy) * w + ix) * c;
                            for (std::int64_t ci = 0; ci < c; ++ci) y[ci] = std::max(y[ci], v[ci]);
                        }
                }
        return out;
    }

    const Tensor4& backward(const Tensor4& grad_out) {
        require(training_ && argmax_.size() == out_.size() && grad_out.shape() == out_.shape(),
                "MaxPool2d::backward", "needs a training-mode forward with output ", shape_string(out_),
                ", got gradient ", shape_string(grad_out));
        dx_.resize(in_shape_);
        dx_.fill(0.0f);
        for (std::size_t i = 0; i < grad_out.size(); ++i) dx_.data()[argmax_[i]] += grad_out.data()[i];
        return dx_;
    }

private:
    // One output pixel's window: input rows [y0, y1) and columns [x0, x1) of batch item b.
    struct Window {
        std::int64_t b, h, w, c, y0, y1, x0, x1;
    };
    // The maximum and its index over the window, for the channels from c0 that F holds, in window
    // order: a later value wins only if larger, or a NaN over a number. The running maximum stays
    // in registers until the window is done (kept in the output, with GCC's scalar code, the
    // stem's pool took 9 % of an 8-channel trunk's training step).
    template <class F>
    static void window_max(const float* x, const Window& win, std::int64_t c0, float* y, std::uint32_t* arg) {
        const auto lane = lanes::iota(F{});
        F best = F{} - std::numeric_limits<float>::infinity();
        std::remove_const_t<decltype(lane)> at{};
        for (std::int64_t iy = win.y0; iy < win.y1; ++iy)
            for (std::int64_t ix = win.x0; ix < win.x1; ++ix) {
                const std::int64_t offset = ((win.b * win.h + iy) * win.w + ix) * win.c + c0;
                const F v = lanes::load<F>(x + offset);
                const auto take = (v > best) | ((v != v) & (best == best));  // branch-free: it vectorises
                best = take ? v : best;
                at = take ? lane + std::uint32_t(offset) : at;
            }
        lanes::store(y + c0, best);
        lanes::store(arg + c0, at);
    }

    int k_, s_, p_;
    bool training_ = false;
    Tensor4::shape_type in_shape_{};
    std::vector<std::uint32_t> argmax_;
    Tensor4 out_, dx_;
};
using MaxPool2d = BasicMaxPool2d<>;

// AdaptiveAvgPool2d(out_h, out_w): output cell (i, j) averages input rows
// [floor(i H / oh), ceil((i + 1) H / oh)) and the same for columns, as PyTorch. (1, 1) is global
// average pooling.
template <class = void>  // lazy: compiled only in the units that use it
class BasicAdaptiveAvgPool2d {
public:
    explicit BasicAdaptiveAvgPool2d(int out_h = 1, int out_w = 1) : oh_(out_h), ow_(out_w) {
        require(out_h > 0 && out_w > 0, "AdaptiveAvgPool2d", "output size ", out_h, "x", out_w, " must be positive");
    }

    void train(bool) {}

    const Tensor4& forward(const Tensor4& x) {
        in_shape_ = x.shape();
        const std::int64_t n = x.shape(0), c = x.shape(3);
        require(x.shape(1) > 0 && x.shape(2) > 0, "AdaptiveAvgPool2d::forward", "empty input ", shape_string(x));
        out_.resize({std::size_t(n), std::size_t(oh_), std::size_t(ow_), std::size_t(c)});
        out_.fill(0.0f);
        each_cell([&](std::int64_t b, std::int64_t i, std::int64_t j, std::int64_t iy, std::int64_t ix, float inv) {
            float* y = out_.data() + ((b * oh_ + i) * ow_ + j) * c;
            const float* v = x.data() + ((b * in_shape_[1] + iy) * in_shape_[2] + ix) * c;
            for (std::int64_t ci = 0; ci < c; ++ci) y[ci] += v[ci] * inv;
        });
        return out_;
    }

    const Tensor4& backward(const Tensor4& grad_out) {
        require(grad_out.shape() == out_.shape() && out_.size() > 0, "AdaptiveAvgPool2d::backward", "gradient ",
                shape_string(grad_out), " vs output ", shape_string(out_));
        const std::int64_t c = in_shape_[3];
        dx_.resize(in_shape_);
        dx_.fill(0.0f);
        each_cell([&](std::int64_t b, std::int64_t i, std::int64_t j, std::int64_t iy, std::int64_t ix, float inv) {
            const float* g = grad_out.data() + ((b * oh_ + i) * ow_ + j) * c;
            float* d = dx_.data() + ((b * in_shape_[1] + iy) * in_shape_[2] + ix) * c;
            for (std::int64_t ci = 0; ci < c; ++ci) d[ci] += g[ci] * inv;
        });
        return dx_;
    }

private:
    // f(batch, out row, out col, in row, in col, 1 / cell area) for every input pixel of every cell.
    template <class F>
    void each_cell(F&& f) const {
        const std::int64_t n = in_shape_[0], h = in_shape_[1], w = in_shape_[2];
        for (std::int64_t b = 0; b < n; ++b)
            for (std::int64_t i = 0; i < oh_; ++i) {
                const std::int64_t y0 = i * h / oh_, y1 = ((i + 1) * h + oh_ - 1) / oh_;
                for (std::int64_t j = 0; j < ow_; ++j) {
                    const std::int64_t x0 = j * w / ow_, x1 = ((j + 1) * w + ow_ - 1) / ow_;
                    const float inv = 1.0f / float((y1 - y0) * (x1 - x0));
                    for (std::int64_t iy = y0; iy < y1; ++iy)
                        for (std::int64_t ix = x0; ix < x1; ++ix) f(b, i, j, iy, ix, inv);
                }
            }
    }

    std::int64_t oh_, ow_;
    Tensor4::shape_type in_shape_{};
    Tensor4 out_, dx_;
};
using AdaptiveAvgPool2d = BasicAdaptiveAvgPool2d<>;

}  // namespace r4d::cnn

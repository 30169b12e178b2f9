#pragma once
// Linear: y = x W^T + b, x [n x in], W [out x in] (PyTorch's layout, so state dicts load as they
// are), b [1 x out] (logical shape [out]). Parameter names: "weight", "bias".
#include <string>

#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"
#include "r4d/nn/init.hpp"
#include "r4d/nn/parameter.hpp"

#if defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__))
#include <immintrin.h>
#endif

namespace r4d::nn {

namespace detail {

// y[i, o] += sum_{k in [k0, k1)} x[i, k] w[o, k] for R rows i of x and O rows o of w, with R x O
// vector accumulators (register blocking: each loaded vector of w serves R rows, each of x O rows).
template <int R, int O>
inline void dot_block(const float* x, Eigen::Index ldx, const float* w, Eigen::Index ldw, Eigen::Index k0,
                      Eigen::Index k1, float* y, Eigen::Index ldy) {
    float sum[R][O] = {};
    Eigen::Index k = k0;
#if defined(__AVX512F__)
    constexpr int lanes = 16;
    __m512 acc[R][O];
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) acc[r][o] = _mm512_setzero_ps();
    for (; k + lanes <= k1; k += lanes) {
        __m512 wv[O];
        for (int o = 0; o < O; ++o) wv[o] = _mm512_loadu_ps(w + o * ldw + k);
        for (int r = 0; r < R; ++r) {
            const __m512 xv = _mm512_loadu_ps(x + r * ldx + k);
            for (int o = 0; o < O; ++o) acc[r][o] = _mm512_fmadd_ps(xv, wv[o], acc[r][o]);
        }
    }
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) sum[r][o] = _mm512_reduce_add_ps(acc[r][o]);
#elif defined(__AVX2__) && defined(__FMA__)
    constexpr int lanes = 8;
    __m256 acc[R][O];
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) acc[r][o] = _mm256_setzero_ps();
    for (; k + lanes <= k1; k += lanes) {
        __m256 wv[O];
        for (int o = 0; o < O; ++o) wv[o] = _mm256_loadu_ps(w + o * ldw + k);
        for (int r = 0; r < R; ++r) {
            const __m256 xv = _mm256_loadu_ps(x + r * ldx + k);
            for (int o = 0; o < O; ++o) acc[r][o] = _mm256_fmadd_ps(xv, wv[o], acc[r][o]);
        }
    }
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) {
            alignas(32) float t[8];
            _mm256_store_ps(t, acc[r][o]);
            for (float v : t) sum[r][o] += v;
        }
#endif
    for (; k < k1; ++k)  // the tail (and the whole range without SIMD)
        for (int r = 0; r < R; ++r)
            for (int o = 0; o < O; ++o) sum[r][o] += x[r * ldx + k] * w[o * ldw + k];
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) y[r * ldy + o] += sum[r][o];
}

template <int R>
inline void dot_rows(const float* x, Eigen::Index ldx, const float* w, Eigen::Index ldw, Eigen::Index outs,
                     Eigen::Index k0, Eigen::Index k1, float* y, Eigen::Index ldy) {
    Eigen::Index o = 0;
    for (; o + 4 <= outs; o += 4) dot_block<R, 4>(x, ldx, w + o * ldw, ldw, k0, k1, y + o, ldy);
    for (; o < outs; ++o) dot_block<R, 1>(x, ldx, w + o * ldw, ldw, k0, k1, y + o, ldy);
}

// Products with up to this many rows take small_rows_product (see the top of the file).
inline constexpr Eigen::Index stream_rows = 64;

// y = x w^T (y resized to [n x out], overwritten), w row-major [out x in], x row-major [n x in].
// Column blocks of 512 keep a block of x (n x 2 KB) in L2 and four weight rows' blocks in L1
// while the weights stream from memory once.
inline void small_rows_product(const Matrix& x, const Matrix& w, Matrix& y) {
    const Eigen::Index n = x.rows(), in = x.cols(), out = w.rows();
    constexpr Eigen::Index block = 512;
    y.setZero(n, out);
    for (Eigen::Index k0 = 0; k0 < in; k0 += block) {
        const Eigen::Index k1 = std::min(in, k0 + block);
        for (Eigen::Index o = 0; o < out; o += 4) {
            const Eigen::Index outs = std::min<Eigen::Index>(4, out - o);
            const float* wo = w.data() + o * in;
            Eigen::Index i = 0;
            for (; i + 4 <= n; i += 4) dot_rows<4>(x.data() + i * in, in, wo, in, outs, k0, k1, y.data() + i * out + o, out);
            for (; i < n; ++i) dot_rows<1>(x.data() + i * in, in, wo, in, outs, k0, k1, y.data() + i * out + o, out);
        }
    }
}

}  // namespace detail

class Linear {
public:
    Parameter weight;
    Parameter bias;  // empty (0 x 0) when the layer has no bias

    Linear() = default;
    // Zero-initialised; load or initialise the weights afterwards.
    Linear(Eigen::Index in, Eigen::Index out, bool with_bias = true)
        : weight(detail::positive(out, "nn::Linear", "out"), detail::positive(in, "nn::Linear", "in")),
          bias_(with_bias) {
        if (with_bias) bias = Parameter(std::vector<std::int64_t>{out}, 1, out);
    }
    // PyTorch's default initialisation (init::torch_default).
    Linear(Eigen::Index in, Eigen::Index out, Rng& rng, bool with_bias = true) : Linear(in, out, with_bias) {
        init::torch_default(weight, bias_ ? &bias : nullptr, rng);
    }

    Eigen::Index in_features() const { return weight.value.cols(); }
    Eigen::Index out_features() const { return weight.value.rows(); }
    bool has_bias() const { return bias_; }

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(join(prefix, "weight"), weight);
        if (bias_) f(join(prefix, "bias"), bias);
    }

    // Caches x for backward (unless cache_input is false: inference, where copying a frame's ROI
    // crops would cost a pass over them). Returns a reference to the layer's output buffer
    // (valid until the next forward).
    const Matrix& forward(const Matrix& x, bool cache_input = true) {
        detail::check_input(x, in_features(), "nn::Linear::forward");
        if (cache_input) x_ = x;
        if (x.rows() <= detail::stream_rows) {
            detail::small_rows_product(x, weight.value, y_);
        } else {
            y_.resize(x.rows(), out_features());
            y_.noalias() = x * weight.value.transpose();
        }
        if (bias_) y_.rowwise() += bias.value.row(0);
        return y_;
    }

    // Accumulates dL/dW += dy^T x and dL/db += sum_rows(dy); returns dL/dx = dy W.
    const Matrix& backward(const Matrix& dy) {
        require(dy.rows() == x_.rows() && dy.cols() == out_features(), "nn::Linear::backward", "upstream gradient ",
                shape_of(dy), " vs expected ", shape_string(x_.rows(), out_features()));
        weight.grad.noalias() += dy.transpose() * x_;
        if (bias_) bias.grad.row(0) += dy.colwise().sum();
        dx_.resize(dy.rows(), in_features());
        dx_.noalias() = dy * weight.value;
        return dx_;
    }

private:
    bool bias_ = true;
    Matrix x_, y_, dx_;
};

}  // namespace r4d::nn

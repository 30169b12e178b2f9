#pragma once
// Linear: y = x W^T + b, x [n x in], W [out x in] (PyTorch's layout, so state dicts load as they
// are), b [1 x out] (logical shape [out]). Parameter names: "weight", "bias".
//
// Forward products with few rows (up to detail::stream_rows) take detail::small_rows_product,
// which streams W once; larger ones go to Eigen's GEMM; bf16 weights take detail::bf16_product
// (all in nn/linear_kernels.hpp), or above bf16_stream_rows rows oneDNN's bf16 matmul where r4d
// is built with oneDNN (its AMX or AVX512_BF16 kernels block the product; the streaming kernel
// gains nothing above ~100 rows).
#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>

#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"
#include "r4d/nn/init.hpp"
#include "r4d/nn/keep.hpp"
#include "r4d/nn/linear_kernels.hpp"
#include "r4d/nn/onednn.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::nn {

// Precision of Linear's forward product (see Linear::set_weight_precision) and of a CNN trunk's
// inference (cnn::ResNetTrunk::set_weight_precision).
enum class Precision { fp32, bf16 };
// Which code runs a CNN trunk's inference: r4d's own (im2col + Eigen GEMM, fp32: the reference)
// or oneDNN (fp32 or bf16; nn/onednn.hpp).
enum class Engine { reference, onednn };
// oneDNN where the build has it (its fp32 agrees with the reference to float rounding and is
// faster), else the reference: the default of training (train::TrainerOptions::engine) and of
// inference (Estimator::set_weight_precision).
constexpr Engine fastest_exact_engine() { return onednn::available() ? Engine::onednn : Engine::reference; }
inline const char* to_string(Engine e) { return e == Engine::onednn ? "oneDNN" : "r4d's own code"; }
// What a trunk's convolutions train on, for the commands' one line: "oneDNN (fp32)".
inline std::string training_description(Engine e, Precision p) {
    return std::string(to_string(e)) + (p == Precision::bf16 ? " (bf16 products, fp32 sums and weights)" : " (fp32)");
}

template <class = void>  // lazy: compiled only in the units that use it
class BasicLinear {
public:
    Parameter weight;
    Parameter bias;  // empty (0 x 0) when the layer has no bias

    BasicLinear() = default;
    // Zero-initialised; load or initialise the weights afterwards.
    BasicLinear(Eigen::Index in, Eigen::Index out, bool with_bias = true)
        : weight(detail::positive(out, "nn::Linear", "out"), detail::positive(in, "nn::Linear", "in")),
          bias_(with_bias) {
        if (with_bias) bias = Parameter(std::vector<std::int64_t>{out}, 1, out);
    }
    // PyTorch's default initialisation (init::torch_default).
    BasicLinear(Eigen::Index in, Eigen::Index out, Rng& rng, bool with_bias = true) : BasicLinear(in, out, with_bias) {
        init::torch_default(weight, bias_ ? &bias : nullptr, rng);
    }

    Eigen::Index in_features() const { return weight.value.cols(); }
    Eigen::Index out_features() const { return weight.value.rows(); }
    bool has_bias() const { return bias_; }

    // Inference option: with Precision::bf16, forward multiplies by a bf16 copy of the weights
    // (half the bytes to stream, twice the products per instruction; x is rounded to bf16 too,
    // sums stay fp32), made HERE from the current weight.value: after changing the weights
    // (loading, an optimiser step) call it again, or the old copy is used. backward always uses
    // the fp32 weights. Where the build or the CPU lacks AVX512_BF16 the layer stays in fp32.
    // Returns the precision now in effect.
    Precision set_weight_precision(Precision p) {
        weight_bf16_.resize(0, 0);
        matmul_.reset();
#if defined(__AVX512BF16__)
        if (p == Precision::bf16 && detail::bf16_available()) detail::to_bf16(weight.value, weight_bf16_);
#endif
#ifdef R4D_HAVE_ONEDNN
        if (weight_bf16_.size() && onednn::bf16_supported()) matmul_ = std::make_shared<const onednn::Bf16Matmul>(weight.value);
#endif
        return weight_precision();
    }
    // Up to this many rows the bf16 product streams the weights with r4d's kernel; above, oneDNN.
    static constexpr Eigen::Index bf16_stream_rows = 4;
    Precision weight_precision() const { return weight_bf16_.size() ? Precision::bf16 : Precision::fp32; }

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(join(prefix, "weight"), weight);
        if (bias_) f(join(prefix, "bias"), bias);
    }

    // Keeps x for backward (keep, nn/keep.hpp: a copy; x itself, which must then stay unchanged
    // until backward; or nothing for inference, where copying a frame's ROI crops would cost a
    // pass over them). Returns a reference to the layer's output buffer (valid until the next
    // forward).
    const Matrix& forward(const Matrix& x, Keep keep = Keep::copy) {
        detail::check_input(x, in_features(), "nn::Linear::forward");
        require(keep == Keep::none || !weight_bf16_.size(), "nn::Linear::forward",
                "bf16 weights are for inference; a training forward (one that keeps its input) needs fp32: call "
                "set_weight_precision(Precision::fp32) first");
        x_.keep(x, keep);
        product(x, y_, own_);
        return y_;
    }

    // The per-call buffers of infer: one per thread that runs the layer.
    struct Scratch {
        Matrix y;
        detail::Bf16Matrix x_bf16;
#ifdef R4D_HAVE_ONEDNN
        onednn::Bf16Matmul::Scratch matmul;
#endif
    };
    // forward without caching, const: any number of threads may infer at once, each with its own
    // Scratch. Returns s.y.
    const Matrix& infer(const Matrix& x, Scratch& s) const {
        detail::check_input(x, in_features(), "nn::Linear::infer");
        product(x, s.y, s);
        return s.y;
    }

    // Accumulates dL/dW += dy^T x and dL/db += sum_rows(dy); returns dL/dx = dy W.
    const Matrix& backward(const Matrix& dy) {
        require(x_.held(), "nn::Linear::backward", "needs a forward that kept its input (not Keep::none) first");
        const Matrix& x = x_.get();
        require(dy.rows() == x.rows() && dy.cols() == out_features(), "nn::Linear::backward", "upstream gradient ",
                shape_of(dy), " vs expected ", shape_string(x.rows(), out_features()));
        if (bias_) bias.grad.row(0) += dy.colwise().sum();
        resize(dx_, dy.rows(), in_features());
        detail::eigen_product(2 * macs(dy.rows()), [&] {
            weight.grad.noalias() += dy.transpose() * x;
            dx_.noalias() = dy * weight.value;
        });
        return dx_;
    }

private:
    double macs(Eigen::Index rows) const { return double(rows) * double(in_features()) * double(out_features()); }

    // y = x W^T + b (y resized); s: the bf16 products' buffers.
    void product(const Matrix& x, Matrix& y, Scratch& s) const {
        if (weight_bf16_.size()) {
            require(weight_bf16_.rows() == out_features() && weight_bf16_.cols() >= in_features(), "nn::Linear",
                    "bf16 weight copy of another shape than weight ", shape_of(weight.value),
                    ": call set_weight_precision again after replacing the weights");
#ifdef R4D_HAVE_ONEDNN
            if (matmul_ && x.rows() > bf16_stream_rows) {
                matmul_->multiply(x, y, s.matmul);
                if (bias_) y.rowwise() += bias.value.row(0);
                return;
            }
#endif
#if defined(__AVX512BF16__)
            detail::bf16_product(x, weight_bf16_, y, s.x_bf16);
#endif
        } else if (x.rows() <= detail::stream_rows) {
            detail::small_rows_product(x, weight.value, y);
        } else {
            resize(y, x.rows(), out_features());
            detail::eigen_product(macs(x.rows()), [&] { y.noalias() = x * weight.value.transpose(); });
        }
        if (bias_) y.rowwise() += bias.value.row(0);
    }

    bool bias_ = true;
    KeptInput<Matrix> x_;
    Matrix y_, dx_;
    detail::Bf16Matrix weight_bf16_;  // empty unless set_weight_precision(Precision::bf16) took effect
    Scratch own_;                     // forward's bf16 buffers
#ifdef R4D_HAVE_ONEDNN
    std::shared_ptr<const onednn::Bf16Matmul> matmul_;  // set with weight_bf16_ where oneDNN runs bf16
#else
    std::shared_ptr<const void> matmul_;
#endif
};
using Linear = BasicLinear<>;

}  // namespace r4d::nn

#pragma once
// Linear: y = x W^T + b, x [n x in], W [out x in] (PyTorch's layout, so state dicts load as they
// are), b [1 x out] (logical shape [out]). Parameter names: "weight", "bias".
#include <string>

#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"
#include "r4d/nn/init.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::nn {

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

    // Caches x for backward. Returns a reference to the layer's output buffer (valid until the
    // next forward).
    const Matrix& forward(const Matrix& x) {
        detail::check_input(x, in_features(), "nn::Linear::forward");
        x_ = x;
        y_.resize(x.rows(), out_features());
        y_.noalias() = x * weight.value.transpose();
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

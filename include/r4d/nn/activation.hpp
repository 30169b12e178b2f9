#pragma once
// Elementwise activations with PyTorch's definitions: ReLU, SELU, Softplus(beta, threshold).
// No parameters; forward caches what backward needs, backward returns dL/dx; infer(x, y) is the
// same map into the caller's buffer, const (thread-safe with one buffer per thread).
#include <cmath>
#include <string>

#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"

namespace r4d::nn {

namespace detail {
template <class Derived>
void check_upstream(const Eigen::DenseBase<Derived>& dy, const Matrix& cached, std::string_view where) {
    check_same_shape(dy, cached, where, "upstream gradient", "expected");
}
}  // namespace detail

class ReLU {
public:
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    using Scratch = Matrix;
    const Matrix& forward(const Matrix& x) { return infer(x, y_); }
    const Matrix& infer(const Matrix& x, Matrix& y) const {
        require_finite(x, "nn::ReLU::forward");
        resize(y, x.rows(), x.cols());
        y = (x.array() > 0.0f).select(x, 0.0f);
        return y;
    }
    // The derivative at 0 is taken as 0, as PyTorch does.
    const Matrix& backward(const Matrix& dy) {
        detail::check_upstream(dy, y_, "nn::ReLU::backward");
        resize(dx_, dy.rows(), dy.cols());
        dx_ = (y_.array() > 0.0f).select(dy, 0.0f);
        return dx_;
    }

private:
    Matrix y_, dx_;
};

// SELU (Klambauer et al. 2017; DisNet): scale * (x > 0 ? x : alpha * (exp(x) - 1)).
class SELU {
public:
    static constexpr float alpha = 1.6732632423543772848170429916717f;
    static constexpr float scale = 1.0507009873554804934193349852946f;

    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    using Scratch = Matrix;
    const Matrix& forward(const Matrix& x) {
        infer(x, y_);
        assign(x_, x);
        return y_;
    }
    const Matrix& infer(const Matrix& x, Matrix& y) const {
        require_finite(x, "nn::SELU::forward");
        resize(y, x.rows(), x.cols());
        y = scale * (x.array() > 0.0f).select(x.array(), alpha * (x.array().exp() - 1.0f));
        return y;
    }
    const Matrix& backward(const Matrix& dy) {
        detail::check_upstream(dy, x_, "nn::SELU::backward");
        resize(dx_, dy.rows(), dy.cols());
        dx_ = dy.array() * (x_.array() > 0.0f).select(scale, scale * alpha * x_.array().exp());
        return dx_;
    }

private:
    Matrix x_, y_, dx_;
};

// Softplus as torch.nn.Softplus(beta, threshold): log(1 + exp(beta x)) / beta, and x itself where
// beta x > threshold (numerical stability).
class Softplus {
public:
    explicit Softplus(float beta = 1.0f, float threshold = 20.0f) : beta_(beta), threshold_(threshold) {
        require(beta > 0.0f && std::isfinite(beta), "nn::Softplus", "beta must be finite and > 0, got ", beta);
    }
    float beta() const { return beta_; }
    float threshold() const { return threshold_; }

    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    using Scratch = Matrix;
    const Matrix& forward(const Matrix& x) {
        infer(x, y_);
        assign(x_, x);
        return y_;
    }
    const Matrix& infer(const Matrix& x, Matrix& y) const {
        require_finite(x, "nn::Softplus::forward");
        resize(y, x.rows(), x.cols());
        for (Eigen::Index i = 0; i < x.size(); ++i) {
            const float bx = beta_ * x.data()[i];
            y.data()[i] = bx > threshold_ ? x.data()[i] : std::log1p(std::exp(bx)) / beta_;
        }
        return y;
    }
    // d/dx = sigmoid(beta x), and 1 above the threshold.
    const Matrix& backward(const Matrix& dy) {
        detail::check_upstream(dy, x_, "nn::Softplus::backward");
        resize(dx_, dy.rows(), dy.cols());
        for (Eigen::Index i = 0; i < dy.size(); ++i) {
            const float bx = beta_ * x_.data()[i];
            dx_.data()[i] = bx > threshold_ ? dy.data()[i] : dy.data()[i] / (1.0f + std::exp(-bx));
        }
        return dx_;
    }

private:
    float beta_ = 1.0f, threshold_ = 20.0f;
    Matrix x_, y_, dx_;
};

}  // namespace r4d::nn

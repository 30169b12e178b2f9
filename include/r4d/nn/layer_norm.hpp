#pragma once
// LayerNorm over the features (columns) of each row, as torch.nn.LayerNorm(width, eps,
// elementwise_affine): y = (x - mean) / sqrt(var + eps) * weight + bias with the biased variance.
// Parameter names: "weight" (ones), "bias" (zeros), both of logical shape [width].
#include <cmath>
#include <string>

#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::nn {

template <class = void>  // lazy: compiled only in the units that use it
class BasicLayerNorm {
public:
    Parameter weight, bias;  // empty without elementwise affine

    BasicLayerNorm() = default;
    explicit BasicLayerNorm(Eigen::Index width, float eps = 1e-5f, bool elementwise_affine = true)
        : eps_(eps), width_(width), affine_(elementwise_affine) {
        require(width > 0, "nn::LayerNorm", "width must be positive, got ", width);
        require(eps >= 0.0f && std::isfinite(eps), "nn::LayerNorm", "eps must be finite and >= 0, got ", eps);
        if (affine_) {
            weight = Parameter(std::vector<std::int64_t>{width}, 1, width);
            weight.value.setOnes();
            bias = Parameter(std::vector<std::int64_t>{width}, 1, width);
        }
    }

    Eigen::Index width() const { return width_; }
    float eps() const { return eps_; }

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        if (!affine_) return;
        f(join(prefix, "weight"), weight);
        f(join(prefix, "bias"), bias);
    }

    const Matrix& forward(const Matrix& x) {
        detail::check_input(x, width_, "nn::LayerNorm::forward");
        normalize(x, xhat_, rstd_, y_);
        return y_;
    }

    // The per-call buffers of infer: one per thread that runs the layer.
    struct Scratch {
        Matrix xhat, y;
        Vector rstd;
    };
    // forward without caching, const (thread-safe with one Scratch per thread). Returns s.y.
    const Matrix& infer(const Matrix& x, Scratch& s) const {
        detail::check_input(x, width_, "nn::LayerNorm::infer");
        normalize(x, s.xhat, s.rstd, s.y);
        return s.y;
    }

    // dx = rstd * (g - mean(g) - xhat * mean(g * xhat)) with g = dy * weight.
    const Matrix& backward(const Matrix& dy) {
        detail::check_same_shape(dy, xhat_, "nn::LayerNorm::backward", "upstream gradient", "expected");
        const Eigen::Index n = dy.rows();
        resize(dx_, n, width_);
        for (Eigen::Index r = 0; r < n; ++r) {
            if (affine_) {
                weight.grad.row(0).array() += dy.row(r).array() * xhat_.row(r).array();
                bias.grad.row(0) += dy.row(r);
                dx_.row(r) = (dy.row(r).array() * weight.value.row(0).array()).matrix();
            } else {
                dx_.row(r) = dy.row(r);
            }
            const float mean_g = dx_.row(r).mean();
            const float mean_gx = dx_.row(r).dot(xhat_.row(r)) / static_cast<float>(width_);
            dx_.row(r) = (rstd_[r] * (dx_.row(r).array() - mean_g - xhat_.row(r).array() * mean_gx)).matrix();
        }
        return dx_;
    }

private:
    void normalize(const Matrix& x, Matrix& xhat, Vector& rstd, Matrix& y) const {
        const Eigen::Index n = x.rows();
        resize(xhat, n, width_);
        resize(rstd, n);
        resize(y, n, width_);
        for (Eigen::Index r = 0; r < n; ++r) {
            const float mean = x.row(r).mean();
            xhat.row(r) = x.row(r).array() - mean;  // two passes: stable for large means
            const float var = xhat.row(r).squaredNorm() / static_cast<float>(width_);
            rstd[r] = 1.0f / std::sqrt(var + eps_);
            xhat.row(r) *= rstd[r];
        }
        if (affine_) {
            for (Eigen::Index r = 0; r < n; ++r)
                y.row(r) = (xhat.row(r).array() * weight.value.row(0).array() + bias.value.row(0).array()).matrix();
        } else {
            y = xhat;
        }
    }

    float eps_ = 1e-5f;
    Eigen::Index width_ = 0;
    bool affine_ = true;
    Matrix xhat_, y_, dx_;
    Vector rstd_;
};
using LayerNorm = BasicLayerNorm<>;

}  // namespace r4d::nn

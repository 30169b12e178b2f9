#pragma once
// Regression losses with PyTorch's definitions and reductions, and an optional mask:
//   SmoothL1Loss(beta): 0.5 d^2 / beta where |d| < beta, else |d| - 0.5 beta (beta = 0: L1)
//   L1Loss: |d|;   MSELoss: d^2;   d = prediction - target.
// forward(prediction, target, mask) returns the reduced value and keeps
//   elements(): the masked elementwise losses (mask * l), and
//   grad():     d value / d prediction (Reduction::None: d l_i / d prediction_i, masked),
// so that a head's backward takes grad() as its upstream gradient (scale it by the loss weight).
// The mask has the prediction's shape, or one column (one weight per row, broadcast over the
// columns); its entries are weights, usually 0 or 1. Mean divides by the mask's total weight
// (PyTorch's mean over the selected entries); a mask of total weight 0 gives value 0 and zero
// gradient (the relative loss of a frame without references), never NaN.
#include <cmath>
#include <string>
#include <string_view>

#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"

namespace r4d::nn {

enum class Reduction { Mean, Sum, None };

namespace detail {

struct SmoothL1Kernel {
    float beta;
    float value(float d) const {
        const float a = std::abs(d);
        return a < beta ? 0.5f * d * d / beta : a - 0.5f * beta;
    }
    float derivative(float d) const {
        if (std::abs(d) < beta) return d / beta;
        return d > 0.0f ? 1.0f : (d < 0.0f ? -1.0f : 0.0f);
    }
};
struct L1Kernel {
    float value(float d) const { return std::abs(d); }
    float derivative(float d) const { return d > 0.0f ? 1.0f : (d < 0.0f ? -1.0f : 0.0f); }  // sign, as PyTorch
};
struct MSEKernel {
    float value(float d) const { return d * d; }
    float derivative(float d) const { return 2.0f * d; }
};

template <class Kernel>
class ElementwiseLoss {
public:
    explicit ElementwiseLoss(Kernel kernel, Reduction reduction, const char* name)
        : kernel_(kernel), reduction_(reduction), name_(name) {}

    Reduction reduction() const { return reduction_; }

    // Returns the mean, the sum, or (Reduction::None) the sum of the masked elementwise losses.
    float forward(const Matrix& prediction, const Matrix& target, const Matrix* mask = nullptr) {
        const std::string where = std::string(name_) + "::forward";
        check_same_shape(prediction, target, where, "prediction", "target");
        require_finite(prediction, where);
        require_finite(target, where);
        if (mask) {
            require(mask->rows() == prediction.rows() && (mask->cols() == prediction.cols() || mask->cols() == 1),
                    where, "mask ", shape_of(*mask), " vs prediction ", shape_of(prediction),
                    ": the mask needs the same shape or one column");
            require_finite(*mask, where);
        }
        const Eigen::Index n = prediction.rows(), c = prediction.cols();
        resize(elements_, n, c);
        resize(grad_, n, c);
        double total = 0.0, weight = 0.0;
        for (Eigen::Index r = 0; r < n; ++r)
            for (Eigen::Index k = 0; k < c; ++k) {
                const float m = mask ? (*mask)(r, mask->cols() == 1 ? 0 : k) : 1.0f;
                const float d = prediction(r, k) - target(r, k);
                elements_(r, k) = m * kernel_.value(d);
                grad_(r, k) = m * kernel_.derivative(d);
                total += elements_(r, k);
                weight += m;
            }
        if (reduction_ == Reduction::Mean) {
            if (weight <= 0.0) {
                grad_.setZero();
                return 0.0f;
            }
            grad_ *= static_cast<float>(1.0 / weight);
            return static_cast<float>(total / weight);
        }
        return static_cast<float>(total);
    }

    const Matrix& elements() const { return elements_; }
    const Matrix& grad() const { return grad_; }

private:
    Kernel kernel_;
    Reduction reduction_;
    const char* name_;
    Matrix elements_, grad_;
};

}  // namespace detail

class SmoothL1Loss : public detail::ElementwiseLoss<detail::SmoothL1Kernel> {
public:
    explicit SmoothL1Loss(float beta = 1.0f, Reduction reduction = Reduction::Mean)
        : ElementwiseLoss({checked_beta(beta)}, reduction, "nn::SmoothL1Loss") {}

private:
    static float checked_beta(float beta) {
        require(beta >= 0.0f && std::isfinite(beta), "nn::SmoothL1Loss", "beta must be finite and >= 0, got ", beta);
        return beta;
    }
};

class L1Loss : public detail::ElementwiseLoss<detail::L1Kernel> {
public:
    explicit L1Loss(Reduction reduction = Reduction::Mean) : ElementwiseLoss({}, reduction, "nn::L1Loss") {}
};

class MSELoss : public detail::ElementwiseLoss<detail::MSEKernel> {
public:
    explicit MSELoss(Reduction reduction = Reduction::Mean) : ElementwiseLoss({}, reduction, "nn::MSELoss") {}
};

}  // namespace r4d::nn

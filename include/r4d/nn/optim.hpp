#pragma once
// Optimisers over any component with visit_parameters, with PyTorch's update rules
// (torch.optim, single-tensor path, float32 arithmetic in the same order), and gradient clipping
// by global norm. Frozen parameters are skipped.
//
//   nn::Adam opt({.lr = 1e-4});
//   nn::zero_grad(model); ... backward ...; nn::clip_grad_norm(model, 10.0); opt.step(model);
//
// State (momentum buffers, moments) is allocated on the first step, in visit order, and reused;
// later steps check that the same parameters (names and shapes) come back, so an optimiser
// cannot silently apply one parameter's moments to another.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::nn {

namespace detail {

// One slot of optimiser state per trainable parameter, matched by name and shape.
struct Slot {
    std::string name;
    Eigen::Index rows = 0, cols = 0;
    Matrix a, b;  // SGD: momentum buffer in a; Adam: exp_avg in a, exp_avg_sq in b
};

class SlotTable {
public:
    // Calls f(Parameter&, Slot&) for each trainable parameter; allocates `buffers` state matrices
    // per slot on the first call.
    template <class Component, class F>
    void for_each(Component& c, int buffers, const char* where, F&& f) {
        std::size_t i = 0;
        const bool first = slots_.empty();
        c.visit_parameters([&](const std::string& name, Parameter& p) {
            if (p.frozen) return;
            require(p.grad.rows() == p.value.rows() && p.grad.cols() == p.value.cols(), where, "parameter '", name,
                    "': gradient ", shape_of(p.grad), " vs value ", shape_of(p.value));
            if (first) {
                Slot s{name, p.value.rows(), p.value.cols(), {}, {}};
                if (buffers > 0) s.a = Matrix::Zero(s.rows, s.cols);
                if (buffers > 1) s.b = Matrix::Zero(s.rows, s.cols);
                slots_.push_back(std::move(s));
            }
            require(i < slots_.size(), where, "parameter '", name, "' was not there at the first step");
            Slot& s = slots_[i++];
            require(s.name == name && s.rows == p.value.rows() && s.cols == p.value.cols(), where, "parameter '",
                    name, "' ", shape_of(p.value), " vs state of '", s.name, "' ", shape_string(s.rows, s.cols),
                    ": the component's parameters changed since the first step");
            f(p, s);
        });
        require(i == slots_.size(), where, "the component has ", i, " trainable parameters, the first step had ",
                slots_.size());
    }
    bool empty() const { return slots_.empty(); }
    const std::vector<Slot>& slots() const { return slots_; }
    // Restored state is checked against the component's parameters at the next step.
    void assign(std::vector<Slot> slots) { slots_ = std::move(slots); }

private:
    std::vector<Slot> slots_;
};

}  // namespace detail

// An optimiser's state (step count, one slot per trainable parameter, by name), for checkpoints
// that continue a training run.
struct OptimizerState {
    std::int64_t steps = 0;
    std::vector<detail::Slot> slots;
};

struct SGDOptions {
    double lr = 1e-2;
    double momentum = 0.0;
    double weight_decay = 0.0;
    bool nesterov = false;  // dampening is 0 (PyTorch's default)
};

// torch.optim.SGD: g = grad + wd * p; buf = g at the first step, else momentum * buf + g;
// g = nesterov ? g + momentum * buf : buf; p -= lr * g.
class SGD {
public:
    explicit SGD(SGDOptions options = {}) : o_(options) {
        require(o_.lr >= 0.0 && o_.momentum >= 0.0 && o_.weight_decay >= 0.0, "nn::SGD",
                "lr, momentum and weight_decay must be >= 0");
        require(!o_.nesterov || o_.momentum > 0.0, "nn::SGD", "nesterov needs momentum > 0");
    }
    double lr() const { return o_.lr; }
    void set_lr(double lr) { o_.lr = lr; }

    template <class Component>
    void step(Component& c) {
        const bool first = slots_.empty();
        const float lr = static_cast<float>(o_.lr), mu = static_cast<float>(o_.momentum),
                    wd = static_cast<float>(o_.weight_decay);
        slots_.for_each(c, o_.momentum != 0.0 ? 1 : 0, "nn::SGD::step", [&](Parameter& p, detail::Slot& s) {
            g_ = p.grad;
            if (wd != 0.0f) g_ += wd * p.value;
            if (mu != 0.0f) {
                if (first)
                    s.a = g_;
                else
                    s.a = mu * s.a + g_;
                if (o_.nesterov)
                    g_ += mu * s.a;
                else
                    g_ = s.a;
            }
            p.value -= lr * g_;
        });
    }

private:
    SGDOptions o_;
    detail::SlotTable slots_;
    Matrix g_;  // scratch, reused
};

struct AdamOptions {
    double lr = 1e-3;
    double beta1 = 0.9, beta2 = 0.999;
    double eps = 1e-8;
    double weight_decay = 0.0;  // Adam: L2 added to the gradient; AdamW: decoupled, default 1e-2
};

namespace detail {

// Adam and AdamW differ only in how weight decay enters (torch.optim.Adam / AdamW, amsgrad off):
// m = b1 m + (1 - b1) g; v = b2 v + (1 - b2) g^2; t += 1;
// p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps).
template <bool Decoupled>
class AdamBase {
public:
    explicit AdamBase(AdamOptions options) : o_(options) {
        require(o_.lr >= 0.0 && o_.eps >= 0.0 && o_.weight_decay >= 0.0, "nn::Adam",
                "lr, eps and weight_decay must be >= 0");
        require(o_.beta1 >= 0.0 && o_.beta1 < 1.0 && o_.beta2 >= 0.0 && o_.beta2 < 1.0, "nn::Adam",
                "betas must lie in [0, 1), got ", o_.beta1, ", ", o_.beta2);
    }
    double lr() const { return o_.lr; }
    void set_lr(double lr) { o_.lr = lr; }
    std::int64_t steps() const { return t_; }
    OptimizerState state() const { return {t_, slots_.slots()}; }
    void set_state(OptimizerState s) {
        t_ = s.steps;
        slots_.assign(std::move(s.slots));
    }

    template <class Component>
    void step(Component& c) {
        ++t_;
        const float lr = static_cast<float>(o_.lr), b1 = static_cast<float>(o_.beta1),
                    b2 = static_cast<float>(o_.beta2), eps = static_cast<float>(o_.eps),
                    wd = static_cast<float>(o_.weight_decay);
        const double bc1 = 1.0 - std::pow(o_.beta1, static_cast<double>(t_));
        const double bc2 = 1.0 - std::pow(o_.beta2, static_cast<double>(t_));
        const float step_size = static_cast<float>(o_.lr / bc1);
        const float bc2_sqrt = static_cast<float>(std::sqrt(bc2));
        slots_.for_each(c, 2, Decoupled ? "nn::AdamW::step" : "nn::Adam::step", [&](Parameter& p, Slot& s) {
            if (Decoupled) p.value *= 1.0f - lr * wd;
            g_ = p.grad;
            if (!Decoupled && wd != 0.0f) g_ += wd * p.value;
            s.a = b1 * s.a + (1.0f - b1) * g_;
            s.b = b2 * s.b + (1.0f - b2) * g_.cwiseProduct(g_);
            p.value.array() -= step_size * s.a.array() / (s.b.array().sqrt() / bc2_sqrt + eps);
        });
    }

private:
    AdamOptions o_;
    std::int64_t t_ = 0;
    SlotTable slots_;
    Matrix g_;
};

}  // namespace detail

class Adam : public detail::AdamBase<false> {
public:
    explicit Adam(AdamOptions options = {}) : AdamBase(options) {}
};

class AdamW : public detail::AdamBase<true> {
public:
    explicit AdamW(AdamOptions options = {.weight_decay = 1e-2}) : AdamBase(options) {}
};

// torch.nn.utils.clip_grad_norm_: scales all trainable gradients by max_norm / (norm + 1e-6)
// when their global 2-norm exceeds max_norm. Returns the norm before clipping; a non-finite norm
// raises r4d::Error (a NaN gradient would otherwise spread into every weight).
template <class Component>
double clip_grad_norm(Component& c, double max_norm) {
    require(max_norm > 0.0, "nn::clip_grad_norm", "max_norm must be > 0, got ", max_norm);
    double sq = 0.0;
    c.visit_parameters([&](const std::string&, Parameter& p) {
        if (p.frozen) return;
        for (Eigen::Index i = 0; i < p.grad.size(); ++i) sq += static_cast<double>(p.grad.data()[i]) * p.grad.data()[i];
    });
    const double norm = std::sqrt(sq);
    require(std::isfinite(norm), "nn::clip_grad_norm", "the gradient norm is not finite");
    const double coef = max_norm / (norm + 1e-6);
    if (coef < 1.0)
        c.visit_parameters([&](const std::string&, Parameter& p) {
            if (!p.frozen) p.grad *= static_cast<float>(coef);
        });
    return norm;
}

}  // namespace r4d::nn

#pragma once
// Learning-rate schedules as factors of the base learning rate, functions of the iteration
// counter t = 0, 1, 2, ... (the number of optimiser steps taken so far):
//   opt.set_lr(base_lr * schedule(t));
// Everything counts iterations; epoch-based milestones are converted once with iters_per_epoch.
// Composition:
//   a * b              both factors multiplied (mmdet style: warm-up on top of step decay)
//   sequence(a, n, b)  a for t < n, then b(t - n) (torch.optim.lr_scheduler.SequentialLR)
// The paper's KITTI schedule, 24 epochs with decay at 16 and 22 after a 500-iteration warm-up:
//   linear_warmup(500, 0.001) * step_decay_epochs({16, 22}, iters_per_epoch, 0.1)
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>
#include <utility>
#include <vector>

#include "r4d/core/error.hpp"

namespace r4d::nn {

class Schedule {
public:
    Schedule() : f_([](std::int64_t) { return 1.0; }) {}
    explicit Schedule(std::function<double(std::int64_t)> f) : f_(std::move(f)) {}

    double operator()(std::int64_t t) const {
        require(t >= 0, "nn::Schedule", "iteration must be >= 0, got ", t);
        return f_(t);
    }

    friend Schedule operator*(Schedule a, Schedule b) {
        return Schedule([a = std::move(a), b = std::move(b)](std::int64_t t) { return a(t) * b(t); });
    }

private:
    std::function<double(std::int64_t)> f_;
};

// torch LinearLR(start_factor, end_factor = 1, total_iters = iters): from start_factor to 1 over
// `iters` iterations, then 1.
inline Schedule linear_warmup(std::int64_t iters, double start_factor = 0.001) {
    require(iters > 0, "nn::linear_warmup", "iters must be > 0, got ", iters);
    require(start_factor > 0.0 && start_factor <= 1.0, "nn::linear_warmup", "start_factor must lie in (0, 1], got ",
            start_factor);
    return Schedule([=](std::int64_t t) {
        if (t >= iters) return 1.0;
        return start_factor + (1.0 - start_factor) * static_cast<double>(t) / static_cast<double>(iters);
    });
}

// torch MultiStepLR(milestones, gamma): gamma^(number of milestones <= t).
inline Schedule step_decay(std::vector<std::int64_t> milestones, double gamma = 0.1) {
    require(std::is_sorted(milestones.begin(), milestones.end()), "nn::step_decay", "milestones must be sorted");
    require(gamma > 0.0, "nn::step_decay", "gamma must be > 0, got ", gamma);
    return Schedule([m = std::move(milestones), gamma](std::int64_t t) {
        const auto passed = std::upper_bound(m.begin(), m.end(), t) - m.begin();
        return std::pow(gamma, static_cast<double>(passed));
    });
}

// Step decay at epoch boundaries: milestone epoch e starts at iteration e * iters_per_epoch.
inline Schedule step_decay_epochs(const std::vector<std::int64_t>& epochs, std::int64_t iters_per_epoch,
                                  double gamma = 0.1) {
    require(iters_per_epoch > 0, "nn::step_decay_epochs", "iters_per_epoch must be > 0, got ", iters_per_epoch);
    std::vector<std::int64_t> iters;
    for (auto e : epochs) iters.push_back(e * iters_per_epoch);
    return step_decay(std::move(iters), gamma);
}

// torch CosineAnnealingLR(T_max = total, eta_min = min_factor * base), closed form:
// min + (1 - min) (1 + cos(pi t / total)) / 2, held at min after `total` iterations.
inline Schedule cosine_decay(std::int64_t total, double min_factor = 0.0) {
    require(total > 0, "nn::cosine_decay", "total must be > 0, got ", total);
    require(min_factor >= 0.0 && min_factor <= 1.0, "nn::cosine_decay", "min_factor must lie in [0, 1], got ",
            min_factor);
    return Schedule([=](std::int64_t t) {
        const double x = static_cast<double>(std::min(t, total)) / static_cast<double>(total);
        return min_factor + (1.0 - min_factor) * 0.5 * (1.0 + std::cos(std::numbers::pi * x));
    });
}

// `first` for t < switch_at, then `second` restarted at 0.
inline Schedule sequence(Schedule first, std::int64_t switch_at, Schedule second) {
    require(switch_at >= 0, "nn::sequence", "switch_at must be >= 0, got ", switch_at);
    return Schedule([first = std::move(first), switch_at, second = std::move(second)](std::int64_t t) {
        return t < switch_at ? first(t) : second(t - switch_at);
    });
}

}  // namespace r4d::nn

#pragma once
// Initialisation with PyTorch's formulas (torch.nn.init), drawn from r4d::Rng in the row-major
// order of Parameter::value. The numbers differ from PyTorch's (another generator); the
// distributions are the same. Fans follow torch.nn.init._calculate_fan_in_and_fan_out on the
// logical shape: [out, in, k...] gives fan_in = in * prod(k), fan_out = out * prod(k).
#include <cmath>
#include <cstdint>

#include "r4d/core/error.hpp"
#include "r4d/core/random.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::nn::init {

struct Fans {
    double in = 0.0, out = 0.0;
};

inline Fans fans(const Parameter& p) {
    require(p.shape.size() >= 2, "nn::init::fans", "fan in and fan out need a shape of rank >= 2, got rank ",
            p.shape.size());
    double receptive = 1.0;
    for (std::size_t i = 2; i < p.shape.size(); ++i) receptive *= static_cast<double>(p.shape[i]);
    return {static_cast<double>(p.shape[1]) * receptive, static_cast<double>(p.shape[0]) * receptive};
}

enum class FanMode { In, Out };

inline void uniform(Parameter& p, Rng& rng, double lo, double hi) {
    for (Eigen::Index i = 0; i < p.value.size(); ++i) p.value.data()[i] = static_cast<float>(rng.uniform(lo, hi));
}

inline void normal(Parameter& p, Rng& rng, double mean, double stddev) {
    for (Eigen::Index i = 0; i < p.value.size(); ++i) p.value.data()[i] = static_cast<float>(rng.normal(mean, stddev));
}

inline void constant(Parameter& p, float value) { p.value.setConstant(value); }

// Gain of leaky_relu with negative slope a (a = 0: ReLU, gain sqrt(2)), as torch.nn.init.calculate_gain.
inline double leaky_relu_gain(double a) { return std::sqrt(2.0 / (1.0 + a * a)); }

// torch.nn.init.kaiming_uniform_(w, a, mode, nonlinearity='leaky_relu'): U(-b, b), b = gain * sqrt(3 / fan).
inline void kaiming_uniform(Parameter& p, Rng& rng, double a = 0.0, FanMode mode = FanMode::In) {
    const Fans f = fans(p);
    const double bound = leaky_relu_gain(a) * std::sqrt(3.0 / (mode == FanMode::In ? f.in : f.out));
    uniform(p, rng, -bound, bound);
}

// torch.nn.init.kaiming_normal_: N(0, std), std = gain / sqrt(fan).
inline void kaiming_normal(Parameter& p, Rng& rng, double a = 0.0, FanMode mode = FanMode::In) {
    const Fans f = fans(p);
    normal(p, rng, 0.0, leaky_relu_gain(a) / std::sqrt(mode == FanMode::In ? f.in : f.out));
}

// torch.nn.init.xavier_uniform_: U(-b, b), b = gain * sqrt(6 / (fan_in + fan_out)).
inline void xavier_uniform(Parameter& p, Rng& rng, double gain = 1.0) {
    const Fans f = fans(p);
    const double bound = gain * std::sqrt(6.0 / (f.in + f.out));
    uniform(p, rng, -bound, bound);
}

// torch.nn.init.xavier_normal_: N(0, std), std = gain * sqrt(2 / (fan_in + fan_out)).
inline void xavier_normal(Parameter& p, Rng& rng, double gain = 1.0) {
    const Fans f = fans(p);
    normal(p, rng, 0.0, gain * std::sqrt(2.0 / (f.in + f.out)));
}

// PyTorch's default for nn.Linear (and nn.Conv2d) via reset_parameters(): weight
// kaiming_uniform(a = sqrt(5)), i.e. U(-1/sqrt(fan_in), 1/sqrt(fan_in)); bias U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
inline void torch_default(Parameter& weight, Parameter* bias, Rng& rng) {
    kaiming_uniform(weight, rng, std::sqrt(5.0));
    if (bias != nullptr) {
        const double bound = 1.0 / std::sqrt(fans(weight).in);
        uniform(*bias, rng, -bound, bound);
    }
}

}  // namespace r4d::nn::init

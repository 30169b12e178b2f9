#pragma once
// What a training step takes and gives: the weights of the losses and the losses of one batch
// (Estimator::train_step; train::Trainer reads both). Each head picks its weight: heads that
// supervise a target's distance take `absolute`, heads that supervise pairs take `relative`,
// heads that predict a spread take `spread` for its likelihood.
#include <string_view>
#include <utility>
#include <vector>

namespace r4d {

struct LossWeights {
    double absolute = 1.0;
    double relative = 1.0;
    double spread = 1.0;
    double beta = 0.05;  // SmoothL1 beta in network units (5 m at the default scale)
};

struct StepLosses {
    double total = 0;  // sum over heads of weight x loss
    std::vector<std::pair<std::string_view, double>> heads{};  // each head's loss by name, in heads<...> order
    int targets = 0, pairs = 0;

    // The loss of the head named `name` (0 when there is none).
    double of(std::string_view name) const {
        for (const auto& [n, v] : heads)
            if (n == name) return v;
        return 0.0;
    }
};

}  // namespace r4d

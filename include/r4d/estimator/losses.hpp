#pragma once
// What a training step takes and gives: the weights of the losses and the losses of one batch
// (Estimator::train_step; train::Trainer reads both).
namespace r4d {

struct LossWeights {
    double absolute = 1.0;
    double relative = 1.0;
    double beta = 0.05;  // SmoothL1 beta in network units (5 m at the default scale)
};

struct StepLosses {
    double total = 0, absolute = 0, relative = 0;
    int targets = 0, pairs = 0;
};

}  // namespace r4d

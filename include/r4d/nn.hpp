#pragma once
// The neural-network core: parameters, layers with explicit forward/backward, losses,
// optimisers, learning-rate schedules, initialisation and the gradient checker.
#include "r4d/nn/activation.hpp"
#include "r4d/nn/check.hpp"
#include "r4d/nn/gradcheck.hpp"
#include "r4d/nn/init.hpp"
#include "r4d/nn/keep.hpp"
#include "r4d/nn/layer_norm.hpp"
#include "r4d/nn/linear.hpp"
#include "r4d/nn/loss.hpp"
#include "r4d/nn/mlp.hpp"
#include "r4d/nn/pair_rows.hpp"
#include "r4d/nn/optim.hpp"
#include "r4d/nn/parameter.hpp"
#include "r4d/nn/schedule.hpp"
#include "r4d/nn/set_ops.hpp"
#include "r4d/nn/sets.hpp"
#include "r4d/nn/threads.hpp"

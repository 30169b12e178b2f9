#pragma once
// The public entry point of r4d: everything a user composes an estimator from.
#include "r4d/backbone/none.hpp"
#include "r4d/backbone/resnet.hpp"
#include "r4d/core.hpp"
#include "r4d/estimator/estimator.hpp"
#include "r4d/features/geometry.hpp"
#include "r4d/features/reference_embedding.hpp"
#include "r4d/features/roi_embedding.hpp"
#include "r4d/fusion/fusion.hpp"
#include "r4d/heads/heads.hpp"
#include "r4d/model/concepts.hpp"
#include "r4d/nn/threads.hpp"
#include "r4d/version.hpp"

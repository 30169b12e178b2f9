#pragma once
// The public entry point of r4d: everything a user composes an estimator from.
#include "r4d/core.hpp"
#include "r4d/nn/parameter.hpp"

#pragma once
#include "r4d/core/box.hpp"
#include "r4d/core/camera.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/frame.hpp"
#include "r4d/core/object.hpp"
#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"

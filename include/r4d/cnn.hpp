#pragma once
// The CNN backend: convolutions, BatchNorm, pooling, ResNet trunks, ROIAlign.
#include "r4d/cnn/batchnorm.hpp"
#include "r4d/cnn/conv2d.hpp"
#include "r4d/cnn/pooling.hpp"
#include "r4d/cnn/resnet_trunk.hpp"
#include "r4d/cnn/roi_align.hpp"

#pragma once
// What the components of an estimator see of one batch of frames: the graph, the backbone's
// feature map (absent for geometry-only estimators) and, in training, where the feature-map
// gradient collects.
#include <span>
#include <string>

#include "r4d/core/tensor.hpp"
#include "r4d/graph/features.hpp"
#include "r4d/graph/graph.hpp"

namespace r4d {

// Sizes a component learns from what feeds it (mlpack's ComputeOutputDimensions idea): the user
// gives a width once, in the type, and input widths follow.
struct SetupInfo {
    int feature_channels = 0;   // channels of the backbone map (0: no backbone)
    int feature_stride = 1;     // input pixels per feature pixel
    double distance_scale = graph::default_distance_scale;
};

// The boxes a node extractor embeds (one row each): targets, references or both, with the batch
// frame and the object class (graph::object_class) of each.
struct NodeBoxes {
    std::span<const Box2D> boxes;
    std::span<const int> frames;
    std::span<const int> classes;
};

struct Context {
    const graph::Graph& graph;
    const Tensor4* features = nullptr;  // {N, h, w, C}, frame i of the graph = batch index i
    Tensor4* feature_grad = nullptr;    // same shape; null at inference
    float spatial_scale = 1.0f;         // 1 / stride
    double distance_scale = graph::default_distance_scale;
    bool training = false;

    const Tensor4& require_features(const char* who) const {
        require(features != nullptr, who, "needs a backbone feature map, but the estimator has none");
        return *features;
    }
};

}  // namespace r4d

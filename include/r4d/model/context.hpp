#pragma once
// What the components of an estimator are told once (SetupInfo) and what they see of one batch of
// frames (Context: the graph, the backbone's feature map, the reference node rows; in training,
// where the gradients of the map and of those rows collect). The layer below the components:
// every component includes this, and this includes no component.
#include <span>
#include <string>
#include <vector>

#include "r4d/core/tensor.hpp"
#include "r4d/graph/graph.hpp"

namespace r4d {

// Everything a component's setup may need, filled by the estimator in composition order: the
// backbone's map (for the node extractors and all later parts), the node width (for the edges
// and later), the pair layout (for the fusion and the heads). A width not yet known is 0. The
// user gives a component's own width once, in its type, and input widths follow (mlpack's
// ComputeOutputDimensions idea).
struct SetupInfo {
    int feature_channels = 0;   // channels of the backbone map (0: no backbone)
    int feature_stride = 1;     // input pixels per feature pixel
    double distance_scale = graph::default_distance_scale;
    Eigen::Index node_width = 0;  // the node extractors' embeddings side by side
    // Column blocks of a pair embedding: [node_width, edge 0, edge 1, ...]; pair_width their sum.
    // A head reads [target embedding | fused reference parts], which has the pair's width too.
    std::vector<Eigen::Index> part_widths{};
    Eigen::Index pair_width = 0;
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
    // The node extractors' rows of the graph's references [references x node_width], present
    // when an edge asks for them (reads_reference_nodes), and where their gradient collects.
    const Matrix* reference_nodes = nullptr;
    Matrix* reference_node_grad = nullptr;

    const Tensor4& require_features(const char* who) const {
        require(features != nullptr, who, "needs a backbone feature map, but the estimator has none");
        return *features;
    }
};

}  // namespace r4d

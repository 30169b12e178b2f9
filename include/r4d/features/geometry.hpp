#pragma once
// Extractors that read box geometry only: GeoDistance<D> (the paper's geo-distance embedding of a
// pair) and BoxEmbedding<D> (a box's monocular cues, the node feature of the geometry-only
// estimator used on KITTI labels, which come without images).
#include <span>
#include <string>
#include <vector>

#include "r4d/estimator/context.hpp"
#include "r4d/graph/features.hpp"
#include "r4d/nn/mlp.hpp"

namespace r4d {

// EdgeExtractor: three Linear + LayerNorm + ReLU layers on graph::geo_features (centres, shift,
// sizes, relative scale, reference distance as the pair sees it, reference kind one-hot).
template <int D>
class GeoDistance {
public:
    static std::string signature() { return "GeoDistance<" + std::to_string(D) + ">"; }
    Eigen::Index dim() const { return D; }
    void setup(const SetupInfo&, Rng& rng) { mlp_ = nn::MLP<>({graph::geo_feature_count, D, D, D}, rng); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
    }
    const Matrix& forward(const Context& ctx) {
        x_ = graph::geo_features(ctx.graph, ctx.distance_scale);
        return mlp_.forward(x_);
    }
    void backward(const Context&, const Matrix& grad) { mlp_.backward(grad); }

private:
    nn::MLP<> mlp_;
    Matrix x_;
};

// NodeExtractor: two Linear + LayerNorm + ReLU layers on graph::box_features.
template <int D>
class BoxEmbedding {
public:
    static std::string signature() { return "BoxEmbedding<" + std::to_string(D) + ">"; }
    Eigen::Index dim() const { return D; }
    void setup(const SetupInfo&, Rng& rng) { mlp_ = nn::MLP<>({graph::box_feature_count, D, D}, rng); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
    }
    const Matrix& forward(const Context& ctx, std::span<const Box2D> boxes, std::span<const int> frames) {
        x_ = graph::box_features(boxes, frames, ctx.graph);
        return mlp_.forward(x_);
    }
    void backward(const Context&, const Matrix& grad) { mlp_.backward(grad); }

private:
    nn::MLP<> mlp_;
    Matrix x_;
};

}  // namespace r4d

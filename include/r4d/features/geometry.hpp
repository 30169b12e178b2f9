#pragma once
// Extractors that read box geometry only: GeoDistance<D> (the paper's geo-distance embedding of a
// pair), GeoRatio<D> (the same cues in ratios, logs and camera angles: what generalises across
// KITTI's drives, docs/results.md) and BoxEmbedding<D> (a box's size and class, the node feature
// of the geometry-only estimator used on KITTI labels, which come without images). BoxEmbedding
// reads the frame's focal length, GeoRatio also its principal point.
#include <span>
#include <string>
#include <vector>

#include "r4d/model/concepts.hpp"
#include "r4d/graph/features.hpp"
#include "r4d/nn/mlp.hpp"

namespace r4d {

namespace detail {
// An EdgeExtractor that embeds per-pair features with three Linear (+ LayerNorm) + ReLU layers.
template <int D, int Inputs, Matrix (*Features)(const graph::Graph&, double), bool Norm>
class PairFeatureMlp {
public:
    static constexpr EdgeRows rows = EdgeRows::per_pair;
    Eigen::Index dim() const { return D; }
    void setup(const SetupInfo&, Rng& rng) { mlp_ = nn::MLP<>({Inputs, D, D, D}, rng, {.norm = Norm}); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
    }
    const Matrix& forward(const Context& ctx) {
        x_ = Features(ctx.graph, ctx.distance_scale);
        return mlp_.forward(x_);
    }
    void backward(const Context&, const Matrix& grad) { mlp_.backward(grad); }

private:
    nn::MLP<> mlp_;
    Matrix x_;
};
}  // namespace detail

// EdgeExtractor: three Linear + LayerNorm + ReLU layers on graph::geo_features (centres, shift,
// sizes, relative scale, reference distance as the pair sees it, reference kind one-hot).
template <int D>
class GeoDistance : public detail::PairFeatureMlp<D, graph::geo_feature_count, graph::geo_features, true> {
public:
    static std::string signature() { return "GeoDistance<" + std::to_string(D) + ">"; }
};

// EdgeExtractor: three Linear + ReLU layers on graph::geo_ratio_features. No LayerNorm: a norm
// over the hidden units removes the magnitude that ratio estimates of a distance live in.
template <int D>
class GeoRatio : public detail::PairFeatureMlp<D, graph::geo_ratio_feature_count, graph::geo_ratio_features, false> {
public:
    static std::string signature() { return "GeoRatio<" + std::to_string(D) + ">"; }
};

// NodeExtractor: two Linear + ReLU layers on graph::box_features (no LayerNorm, as GeoRatio).
template <int D>
class BoxEmbedding {
public:
    static std::string signature() { return "BoxEmbedding<" + std::to_string(D) + ">"; }
    Eigen::Index dim() const { return D; }
    void setup(const SetupInfo&, Rng& rng) { mlp_ = nn::MLP<>({graph::box_feature_count, D, D}, rng, {.norm = false}); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
    }
    const Matrix& forward(const Context& ctx, const NodeBoxes& nodes) {
        x_ = graph::box_features(nodes.boxes, nodes.frames, nodes.classes, ctx.graph);
        return mlp_.forward(x_);
    }
    void backward(const Context&, const Matrix& grad) { mlp_.backward(grad); }

private:
    nn::MLP<> mlp_;
    Matrix x_;
};

}  // namespace r4d

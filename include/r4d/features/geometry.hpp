#pragma once
// Extractors that read box geometry only: GeoDistance<D> (the paper's geo-distance embedding of a
// pair), GeoRatio<D> (the same cues in ratios, logs and camera angles: what generalises across
// KITTI's drives, docs/results.md) and BoxEmbedding<D> (a box's size and class, the node feature
// of the geometry-only estimator used on KITTI labels, which come without images);
// ReferenceConfidence<D> (a reference's confidence and kind, for sources that grade their
// references or kinds of a user's own); TemporalFeatures<D> (a track's own past as a
// reference). BoxEmbedding
// reads the frame's focal length, GeoRatio also its principal point.
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "r4d/model/concepts.hpp"
#include "r4d/graph/inputs.hpp"
#include "r4d/nn/mlp.hpp"

namespace r4d {

namespace detail {
// A feature matrix (one row per item) through an MLP of Linear (+ LayerNorm) + ReLU layers: the
// body of the geometry extractors.
template <int D>
class FeatureMlp {
public:
    Eigen::Index dim() const { return D; }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
    }
    void backward(const Context&, const Matrix& grad) { mlp_.backward(grad); }
    struct Scratch {
        Matrix x;
        nn::MLP<>::Scratch mlp;
    };

protected:
    void build(const std::vector<Eigen::Index>& widths, Rng& rng, bool norm) {
        mlp_ = nn::MLP<>(widths, rng, {.norm = norm});
    }
    const Matrix& embed(Matrix features) {
        x_ = std::move(features);
        return mlp_.forward(x_);
    }
    const Matrix& embed(Matrix features, Scratch& s) const {
        s.x = std::move(features);
        return mlp_.infer(s.x, s.mlp);
    }

private:
    nn::MLP<> mlp_;
    Matrix x_;
};

// An EdgeExtractor that embeds per-pair features Features(graph, scale) with three layers.
template <int D, int Inputs, Matrix (*Features)(const graph::Graph&, double), bool Norm>
class PairFeatureMlp : public FeatureMlp<D> {
public:
    static constexpr EdgeRows rows = EdgeRows::per_pair;
    using Scratch = typename FeatureMlp<D>::Scratch;
    void setup(const SetupInfo&, Rng& rng) { this->build({Inputs, D, D, D}, rng, Norm); }
    const Matrix& forward(const Context& ctx) { return this->embed(Features(ctx.graph, ctx.distance_scale)); }
    const Matrix& infer(const Context& ctx, Scratch& s) const {
        return this->embed(Features(ctx.graph, ctx.distance_scale), s);
    }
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

// EdgeExtractor: three Linear + ReLU layers on graph::reference_confidence_features (the
// reference's confidence and its kind among all max_reference_kinds): a source's own trust in a
// reference, and a user's own kinds told apart. Add it beside the geometric pair features:
// edges<SharedReference, GeoRatio<64>, ReferenceConfidence<16>>.
template <int D>
class ReferenceConfidence
    : public detail::PairFeatureMlp<D, graph::reference_confidence_feature_count, graph::reference_confidence_features,
                                    false> {
public:
    static std::string signature() { return "ReferenceConfidence<" + std::to_string(D) + ">"; }
};

// EdgeExtractor: three Linear + ReLU layers on graph::temporal_features (a past observation of a
// track as a reference: size ratios then/now and the changes of distance they imply, the ego's
// advance, age, measured or estimated). Add it
// beside the geometric pair features: edges<SharedReference, GeoRatio<64>, TemporalFeatures<32>>.
template <int D>
class TemporalFeatures
    : public detail::PairFeatureMlp<D, graph::temporal_feature_count, graph::temporal_features, false> {
public:
    static std::string signature() { return "TemporalFeatures<" + std::to_string(D) + ">"; }
};

// NodeExtractor: two Linear + ReLU layers on graph::box_features (no LayerNorm, as GeoRatio).
template <int D>
class BoxEmbedding : public detail::FeatureMlp<D> {
public:
    using Scratch = typename detail::FeatureMlp<D>::Scratch;
    static std::string signature() { return "BoxEmbedding<" + std::to_string(D) + ">"; }
    void setup(const SetupInfo&, Rng& rng) { this->build({graph::box_feature_count, D, D}, rng, false); }
    const Matrix& forward(const Context& ctx, const NodeBoxes& nodes) {
        return this->embed(graph::box_features(nodes.boxes, nodes.frames, nodes.classes, ctx.graph));
    }
    const Matrix& infer(const Context& ctx, const NodeBoxes& nodes, Scratch& s) const {
        return this->embed(graph::box_features(nodes.boxes, nodes.frames, nodes.classes, ctx.graph), s);
    }
};

}  // namespace r4d

#pragma once
// The contracts between an estimator's parts. Each concept has its prose contract beside it; the
// compiler enforces the shape, and Estimator names the concept a wrong part breaks in one line.
//
// All components: visit_parameters(f, prefix) (see nn/parameter.hpp), setup(SetupInfo, Rng&)
// (sizes weights from what feeds them; called once, in order, by the estimator's constructor),
// and signature() naming the component in weight files ("GeoDistance<256>").
#include <concepts>
#include <span>
#include <string>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/estimator/context.hpp"
#include "r4d/nn/pair_rows.hpp"
#include "r4d/nn/parameter.hpp"
#include "r4d/nn/sets.hpp"

namespace r4d {

namespace detail {
struct ParameterSink {
    void operator()(const std::string&, nn::Parameter&) const {}
};
}  // namespace detail

template <class C>
concept Component = requires(C c, const SetupInfo& info, Rng& rng, detail::ParameterSink sink) {
    c.setup(info, rng);
    c.visit_parameters(sink, std::string());
    { c.signature() } -> std::convertible_to<std::string>;
};

// Backbone: image batch {N, H, W, Cin} -> feature map {N, H/s, W/s, C}. forward caches for
// backward when training; backward(grad of the map) accumulates parameter gradients.
// `has_features` false marks the geometry-only estimator (no image is read at all).
template <class B>
concept Backbone = Component<B> && requires(B b, const Tensor4& x, bool on) {
    { B::has_features } -> std::convertible_to<bool>;
    { b.out_channels() } -> std::convertible_to<int>;
    { b.stride() } -> std::convertible_to<int>;
    { b.in_channels() } -> std::convertible_to<int>;
    { b.forward(x) } -> std::convertible_to<const Tensor4&>;
    b.backward(x);
    b.train(on);
};

// NodeExtractor: one embedding row per box. forward(ctx, NodeBoxes) -> [n x dim];
// backward(ctx, grad [n x dim]) accumulates parameter gradients and, when ctx.feature_grad is
// set, the feature-map gradient.
template <class N>
concept NodeExtractor = Component<N> && requires(N n, const Context& ctx, const NodeBoxes& nodes, const Matrix& g) {
    { n.dim() } -> std::convertible_to<Eigen::Index>;
    { n.forward(ctx, nodes) } -> std::convertible_to<const Matrix&>;
    n.backward(ctx, g);
};

// EdgeExtractor: one embedding row per target-reference pair of ctx.graph, in pair order; or, for
// a part that depends on the reference alone, `static constexpr bool per_reference = true` and one
// row per reference of ctx.graph (the estimator gathers it for every pair, and its first-layer
// terms are computed once per reference). backward takes the gradient of those same rows.
template <class E>
concept EdgeExtractor = Component<E> && requires(E e, const Context& ctx, const Matrix& g) {
    { e.dim() } -> std::convertible_to<Eigen::Index>;
    { e.forward(ctx) } -> std::convertible_to<const Matrix&>;
    e.backward(ctx, g);
};

template <class E>
constexpr bool per_reference() {
    if constexpr (requires { E::per_reference; }) return E::per_reference;
    return false;
}

// FusionPolicy: combines the pair embeddings of each target (sets of consecutive pairs) into one
// row: fused = sum_p w_p pair_p with weights summing to 1 over a non-empty set; an empty set
// gives a zero row. The pairs come as nn::PairRows (column blocks; pairs.dense() materialises
// them, PairGrads::add takes a dense gradient back). weights() are those of the last forward,
// one per pair; backward(d_fused, d_pairs) adds the pairs' gradient into d_pairs.
template <class F>
concept FusionPolicy = Component<F> && requires(F f, const nn::PairRows& pairs, const nn::Sets& sets,
                                                const Matrix& g, nn::PairGrads& d_pairs) {
    { f.forward(pairs, sets) } -> std::convertible_to<const Matrix&>;
    { f.weights() } -> std::convertible_to<const Matrix&>;
    f.backward(g, d_pairs);
};

// DistanceHead: an MLP from an embedding to one number in units of ctx.distance_scale.
// `on_pairs` false: reads the fused target embedding (a Matrix), predicts the distance (absolute
// head); true: reads every pair embedding (nn::PairRows), predicts d_target - d_reference
// (relative head), and its backward adds the pairs' gradient into an nn::PairGrads.
template <class H>
concept DistanceHead = Component<H> && requires { { H::on_pairs } -> std::convertible_to<bool>; } &&
                       ((H::on_pairs && requires(H h, const nn::PairRows& pairs, const Matrix& g, nn::PairGrads& d) {
                            { h.forward(pairs) } -> std::convertible_to<const Matrix&>;
                            h.backward(g, d);
                        }) ||
                        (!H::on_pairs && requires(H h, const Matrix& x) {
                            { h.forward(x) } -> std::convertible_to<const Matrix&>;
                            { h.backward(x) } -> std::convertible_to<const Matrix&>;
                        }));

// ReferenceLike: anything that can serve as a reference (a user's own type plugs in here).
template <class R>
concept ReferenceLike = requires(const R r) {
    { r.box } -> std::convertible_to<Box2D>;
    { r.distance } -> std::convertible_to<double>;
    { r.kind } -> std::convertible_to<ReferenceKind>;
    { r.confidence } -> std::convertible_to<double>;
};

inline Reference to_reference(const ReferenceLike auto& r) {
    return Reference{r.box, static_cast<double>(r.distance), r.kind, static_cast<double>(r.confidence), {}};
}

}  // namespace r4d

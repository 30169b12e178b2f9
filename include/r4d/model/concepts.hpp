#pragma once
// The contracts between an estimator's parts. Each concept has its prose contract beside it; the
// compiler enforces the shape, and Estimator names the concept a wrong part breaks in one line.
//
// All components: visit_parameters(f, prefix) (see nn/parameter.hpp), setup(SetupInfo, Rng&)
// (the one setup call: sizes the weights from the widths in SetupInfo; called once, in
// composition order, by the estimator's constructor), and signature() naming the component in
// weight files ("GeoDistance<256>").
//
// Two paths through every part: training (forward caches in the part what backward reads;
// backward accumulates parameter gradients) and inference, `infer(..., Scratch&) const`, which
// computes what forward computes in evaluation mode with every buffer in the caller's Scratch
// (a type of the part's, default-constructible): any number of threads infer at once, each with
// its own scratch, and a scratch reused for inputs of the same size allocates nothing.
#include <concepts>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/model/context.hpp"
#include "r4d/model/head_io.hpp"
#include "r4d/model/losses.hpp"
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
concept Backbone = Component<B> && requires(B b, const B& cb, const Tensor4& x, bool on, typename B::Scratch& s) {
    { B::has_features } -> std::convertible_to<bool>;
    { b.out_channels() } -> std::convertible_to<int>;
    { b.stride() } -> std::convertible_to<int>;
    { b.in_channels() } -> std::convertible_to<int>;
    { b.forward(x) } -> std::convertible_to<const Tensor4&>;
    b.backward(x);
    b.train(on);
    { cb.infer(x, s) } -> std::convertible_to<const Tensor4&>;
};

// NodeExtractor: one embedding row per box. forward(ctx, NodeBoxes) -> [n x dim];
// backward(ctx, grad [n x dim]) accumulates parameter gradients and, when ctx.feature_grad is
// set, the feature-map gradient.
template <class N>
concept NodeExtractor = Component<N> && requires(N n, const N& cn, const Context& ctx, const NodeBoxes& nodes,
                                                 const Matrix& g, typename N::Scratch& s) {
    { n.dim() } -> std::convertible_to<Eigen::Index>;
    { n.forward(ctx, nodes) } -> std::convertible_to<const Matrix&>;
    n.backward(ctx, g);
    { cn.infer(ctx, nodes, s) } -> std::convertible_to<const Matrix&>;
};

// What the rows of an edge extractor's output are (its `static constexpr EdgeRows rows`).
enum class EdgeRows {
    per_pair,       // one row per target-reference pair of ctx.graph, in pair order
    per_reference,  // one row per reference of ctx.graph: the estimator gathers it for every pair,
                    // and the first layers' reference terms are computed once per reference
    per_reference_from_nodes,  // per reference, and read from ctx.reference_nodes: the estimator
                               // then embeds the references with its node extractors, in the
                               // targets' batched call, and collects ctx.reference_node_grad
};

// EdgeExtractor: forward(ctx) -> [rows x dim] as `rows` says; backward(ctx, grad of those rows)
// accumulates parameter gradients (and ctx.feature_grad / ctx.reference_node_grad where set).
// dim() is valid after setup.
template <class E>
concept EdgeExtractor = Component<E> && requires(E e, const E& ce, const Context& ctx, const Matrix& g,
                                                 typename E::Scratch& s) {
    { E::rows } -> std::convertible_to<EdgeRows>;
    { e.dim() } -> std::convertible_to<Eigen::Index>;
    { e.forward(ctx) } -> std::convertible_to<const Matrix&>;
    e.backward(ctx, g);
    { ce.infer(ctx, s) } -> std::convertible_to<const Matrix&>;
};

// FusionPolicy: combines the pair embeddings of each target (sets of consecutive pairs) into one
// row: fused = sum_p w_p pair_p with weights summing to 1 over a non-empty set; an empty set
// gives a zero row. The pairs come as nn::PairRows (column blocks; pairs.dense() materialises
// them, PairGrads::add takes a dense gradient back). weights() are those of the last forward,
// one per pair; backward(d_fused, d_pairs) adds the pairs' gradient into d_pairs;
// infer(pairs, sets, weights, s) writes the weights [pairs x 1] and returns the fused rows.
template <class F>
concept FusionPolicy = Component<F> && requires(F f, const F& cf, const nn::PairRows& pairs, const nn::Sets& sets,
                                                const Matrix& g, nn::PairGrads& d_pairs, Matrix& w,
                                                typename F::Scratch& s) {
    { f.forward(pairs, sets) } -> std::convertible_to<const Matrix&>;
    { f.weights() } -> std::convertible_to<const Matrix&>;
    f.backward(g, d_pairs);
    { cf.infer(pairs, sets, w, s) } -> std::convertible_to<const Matrix&>;
};

// DistanceHead: a head owns its role. Training: forward(in) computes its outputs for the batch
// (in units of in.distance_scale) and loss(in, labels, w, d) is the head's loss against the
// targets' distances (labels [targets x 1], network units, distance augmentation included),
// adding its gradient into d. Inference: infer(in, s) computes the outputs into s;
// distance(in, t, s) is target t's distance in metres as this head predicts it (the estimator
// asks the first head of heads<...>; the others supervise only); describe(in, t, p, s) adds this
// head's per-target outputs to a prediction (the relative head: d_t - d_ref per reference).
// `name` names its parameters (heads.<name>.*) and must differ between the heads of one
// estimator.
template <class H>
concept DistanceHead = Component<H> && requires(H h, const H& ch, const HeadInput& in, const Matrix& labels,
                                               const LossWeights& w, HeadGrads& d, int t, TargetPrediction& p,
                                               typename H::Scratch& s) {
    { H::name } -> std::convertible_to<std::string_view>;
    h.forward(in);
    { h.loss(in, labels, w, d) } -> std::convertible_to<HeadLoss>;
    ch.infer(in, s);
    { ch.distance(in, t, s) } -> std::convertible_to<double>;
    ch.describe(in, t, p, s);
};

// ReferenceLike: anything that can serve as a reference (a user's own type plugs in here).
template <class R>
concept ReferenceLike = requires(const R r) {
    { r.box } -> std::convertible_to<Box2D>;
    { r.distance } -> std::convertible_to<double>;
    { r.kind } -> std::convertible_to<ReferenceKind>;
    { r.confidence } -> std::convertible_to<double>;
};

// A ReferenceLike value as the library's Reference; a `type` member (the class name) is kept.
inline Reference to_reference(const ReferenceLike auto& r) {
    Reference out{r.box, static_cast<double>(r.distance), r.kind, static_cast<double>(r.confidence), {}};
    if constexpr (requires { std::string(r.type); }) out.type = std::string(r.type);
    return out;
}

}  // namespace r4d

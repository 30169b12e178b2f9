#pragma once
// The reference's own embedding as a pair feature, in its two spellings:
//   SharedReference            the reference goes through the estimator's node extractors, with
//                              the targets' weights, in the same batched call as the targets;
//   ReferenceEmbedding<Node>   the reference has a node extractor of its own (separate weights).
// Either way each reference is embedded once per batch and the estimator gathers its row for every
// pair that uses it (per-reference rows: the first layers' reference terms are computed once).
#include <string>

#include "r4d/model/concepts.hpp"

namespace r4d {

// EdgeExtractor: the reference's node embedding, by the estimator's node extractors with the
// targets' weights (read from ctx.reference_nodes; its gradient goes back through them).
class SharedReference {
public:
    static constexpr EdgeRows rows = EdgeRows::per_reference_from_nodes;
    static std::string signature() { return "SharedReference"; }
    Eigen::Index dim() const { return width_; }
    void setup(const SetupInfo& info, Rng&) {
        require(info.node_width > 0, "SharedReference", "needs node extractors (node_width is 0)");
        width_ = info.node_width;
    }
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}
    const Matrix& forward(const Context& ctx) const {
        require(ctx.reference_nodes != nullptr, "SharedReference", "the context carries no reference node rows");
        return *ctx.reference_nodes;
    }
    void backward(const Context& ctx, const Matrix& grad) const {
        if (ctx.reference_node_grad) *ctx.reference_node_grad += grad;
    }
    struct Scratch {};
    const Matrix& infer(const Context& ctx, Scratch&) const { return forward(ctx); }

private:
    Eigen::Index width_ = 0;
};

// EdgeExtractor: the reference's embedding by its own node extractor.
template <NodeExtractor Node>
class ReferenceEmbedding {
public:
    static constexpr EdgeRows rows = EdgeRows::per_reference;
    static std::string signature() { return "ReferenceEmbedding<" + Node::signature() + ">"; }
    Eigen::Index dim() const { return node_.dim(); }
    void setup(const SetupInfo& info, Rng& rng) { node_.setup(info, rng); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        node_.visit_parameters(f, prefix);
    }
    const Matrix& forward(const Context& ctx) {
        const auto& g = ctx.graph;
        return node_.forward(ctx, NodeBoxes{g.ref_box, g.ref_frame, g.ref_class});
    }
    void backward(const Context& ctx, const Matrix& grad) { node_.backward(ctx, grad); }
    using Scratch = typename Node::Scratch;
    const Matrix& infer(const Context& ctx, Scratch& s) const {
        const auto& g = ctx.graph;
        return node_.infer(ctx, NodeBoxes{g.ref_box, g.ref_frame, g.ref_class}, s);
    }

private:
    Node node_;
};

}  // namespace r4d

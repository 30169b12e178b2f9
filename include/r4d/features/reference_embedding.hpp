#pragma once
// The reference's own embedding as a pair feature, in its two spellings:
//   SharedReference            the reference goes through the estimator's node extractors, with
//                              the targets' weights, in the same batched call as the targets;
//   ReferenceEmbedding<Node>   the reference has a node extractor of its own (separate weights).
// Either way each reference is embedded once per batch and the estimator gathers its row for every
// pair that uses it (a per-reference part: the first layers' reference terms are computed once).
#include <string>

#include "r4d/estimator/concepts.hpp"

namespace r4d {

// Tag: "the pair embedding includes the reference's node embedding (shared weights)".
struct SharedReference {
    static std::string signature() { return "SharedReference"; }
    void setup(const SetupInfo&, Rng&) {}
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}
};

// EdgeExtractor: the reference's embedding by its own node extractor.
template <NodeExtractor Node>
class ReferenceEmbedding {
public:
    static constexpr bool per_reference = true;  // one row per reference, not per pair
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

private:
    Node node_;
};

}  // namespace r4d

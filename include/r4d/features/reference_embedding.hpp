#pragma once
// The reference's own embedding as a pair feature, in its two spellings:
//   SharedReference            the reference goes through the estimator's node extractors, with
//                              the targets' weights, in the same batched call as the targets;
//   ReferenceEmbedding<Node>   the reference has a node extractor of its own (separate weights).
// Either way each reference is embedded once per frame and its row is gathered for every pair
// that uses it; backward scatters the pair gradients back onto the reference rows.
#include <string>
#include <vector>

#include "r4d/estimator/concepts.hpp"

namespace r4d {

// Tag: "the pair embedding includes the reference's node embedding (shared weights)".
struct SharedReference {
    static std::string signature() { return "SharedReference"; }
    void setup(const SetupInfo&, Rng&) {}
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}
};

namespace detail {
// rows[pair] = source[index[pair]]
inline void gather_rows(const Matrix& source, const std::vector<int>& index, Matrix& rows) {
    rows.resize(static_cast<Eigen::Index>(index.size()), source.cols());
    for (std::size_t p = 0; p < index.size(); ++p) rows.row(static_cast<Eigen::Index>(p)) = source.row(index[p]);
}
// grad_source[index[pair]] += grad_rows[pair]
inline void scatter_add_rows(const Matrix& grad_rows, const std::vector<int>& index, Eigen::Index count,
                             Matrix& grad_source) {
    grad_source.setZero(count, grad_rows.cols());
    for (std::size_t p = 0; p < index.size(); ++p)
        grad_source.row(index[p]) += grad_rows.row(static_cast<Eigen::Index>(p));
}
}  // namespace detail

// EdgeExtractor: the reference's embedding by its own node extractor.
template <NodeExtractor Node>
class ReferenceEmbedding {
public:
    static std::string signature() { return "ReferenceEmbedding<" + Node::signature() + ">"; }
    Eigen::Index dim() const { return node_.dim(); }
    void setup(const SetupInfo& info, Rng& rng) { node_.setup(info, rng); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        node_.visit_parameters(f, prefix);
    }
    const Matrix& forward(const Context& ctx) {
        const Matrix& refs = node_.forward(ctx, ctx.graph.ref_box, ctx.graph.ref_frame);
        detail::gather_rows(refs, ctx.graph.pair_ref, rows_);
        return rows_;
    }
    void backward(const Context& ctx, const Matrix& grad) {
        detail::scatter_add_rows(grad, ctx.graph.pair_ref, ctx.graph.references(), grad_refs_);
        node_.backward(ctx, grad_refs_);
    }

private:
    Node node_;
    Matrix rows_, grad_refs_;
};

}  // namespace r4d

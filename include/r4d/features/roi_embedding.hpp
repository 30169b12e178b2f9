#pragma once
// Node and edge extractors that crop the backbone map with ROIAlign and embed the crop with one
// FC + ReLU: RoiEmbedding<D> (a box's own crop: targets, and references when shared) and
// UnionEmbedding<D> (the union box of a target-reference pair). The FC's input width
// (pool x pool x C, channels-last order) follows from the backbone.
#include <span>
#include <string>
#include <vector>

#include "r4d/cnn/roi_align.hpp"
#include "r4d/model/concepts.hpp"
#include "r4d/nn/activation.hpp"
#include "r4d/nn/linear.hpp"

namespace r4d {

namespace detail {

// ROIAlign -> Linear -> ReLU over a list of boxes.
template <int D, int Pool>
class RoiFc {
public:
    static_assert(D > 0 && Pool > 0);

    void setup(const SetupInfo& info, Rng& rng, const char* who) {
        require(info.feature_channels > 0, who, "needs a backbone (feature_channels is 0)");
        roi_ = cnn::RoiAlign({.output_height = Pool,
                              .output_width = Pool,
                              .spatial_scale = 1.0f / static_cast<float>(info.feature_stride),
                              .sampling_ratio = 2,
                              .aligned = true});
        fc_ = nn::Linear(Eigen::Index(Pool) * Pool * info.feature_channels, D, rng);
    }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix) {
        fc_.visit_parameters(f, nn::join(prefix, "fc"));
    }
    nn::Precision set_weight_precision(nn::Precision p) { return fc_.set_weight_precision(p); }

    const Matrix& forward(const Context& ctx, std::span<const Box2D> boxes, std::span<const int> frames,
                          const char* who) {
        rois_.clear();
        for (std::size_t i = 0; i < boxes.size(); ++i) rois_.emplace_back(frames[i], boxes[i]);
        // Into the kept buffer (a frame's crops are ~100 MB at the paper's size: no fresh
        // allocation per call); the FC keeps its input only when backward will need it.
        roi_.forward(ctx.require_features(who), rois_, crops_);
        return relu_.forward(fc_.forward(crops_, ctx.training));
    }
    void backward(const Context& ctx, const Matrix& grad) {
        const Matrix& d_crops = fc_.backward(relu_.backward(grad));
        if (ctx.feature_grad) roi_.backward(d_crops, *ctx.feature_grad);
    }

private:
    cnn::RoiAlign roi_;
    nn::Linear fc_;
    nn::ReLU relu_;
    std::vector<cnn::RoiBox> rois_;
    Matrix crops_;
};

}  // namespace detail

// NodeExtractor: a box's ROI feature, pooled Pool x Pool, embedded to D.
template <int D, int Pool = 7>
class RoiEmbedding {
public:
    static std::string signature() { return "RoiEmbedding<" + std::to_string(D) + "," + std::to_string(Pool) + ">"; }
    Eigen::Index dim() const { return D; }
    void setup(const SetupInfo& info, Rng& rng) { net_.setup(info, rng, "RoiEmbedding"); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        net_.visit_parameters(f, prefix);
    }
    const Matrix& forward(const Context& ctx, const NodeBoxes& nodes) {
        return net_.forward(ctx, nodes.boxes, nodes.frames, "RoiEmbedding");
    }
    void backward(const Context& ctx, const Matrix& grad) { net_.backward(ctx, grad); }
    // The ROI FC's forward in bf16 (inference; see nn::Linear::set_weight_precision).
    nn::Precision set_weight_precision(nn::Precision p) { return net_.set_weight_precision(p); }

private:
    detail::RoiFc<D, Pool> net_;
};

// EdgeExtractor: the ROI feature of the union box of target and reference, embedded to D.
template <int D, int Pool = 7>
class UnionEmbedding {
public:
    static constexpr EdgeRows rows = EdgeRows::per_pair;
    static std::string signature() { return "UnionEmbedding<" + std::to_string(D) + "," + std::to_string(Pool) + ">"; }
    Eigen::Index dim() const { return D; }
    void setup(const SetupInfo& info, Rng& rng) { net_.setup(info, rng, "UnionEmbedding"); }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        net_.visit_parameters(f, prefix);
    }
    const Matrix& forward(const Context& ctx) {
        graph::union_boxes(ctx.graph, boxes_);
        frames_.clear();
        for (int t : ctx.graph.pair_target) frames_.push_back(ctx.graph.target_frame[t]);
        return net_.forward(ctx, boxes_, frames_, "UnionEmbedding");
    }
    void backward(const Context& ctx, const Matrix& grad) { net_.backward(ctx, grad); }
    // The ROI FC's forward in bf16 (inference; see nn::Linear::set_weight_precision).
    nn::Precision set_weight_precision(nn::Precision p) { return net_.set_weight_precision(p); }

private:
    detail::RoiFc<D, Pool> net_;
    std::vector<Box2D> boxes_;
    std::vector<int> frames_;
};

}  // namespace r4d

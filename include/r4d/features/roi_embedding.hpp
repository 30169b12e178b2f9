#pragma once
// Node and edge extractors that crop the backbone map with ROIAlign and embed the crop with one
// FC + ReLU: RoiEmbedding<D> (a box's own crop: targets, and references when shared) and
// UnionEmbedding<D> (the union box of a target-reference pair). The FC's input width
// (pool x pool x C, channels-last order) follows from the backbone.
#include <span>
#include <string>
#include <vector>

#include "r4d/cnn/roi_align.hpp"
#include "r4d/graph/inputs.hpp"
#include "r4d/model/concepts.hpp"
#include "r4d/nn/activation.hpp"
#include "r4d/nn/linear.hpp"

namespace r4d {

namespace detail {

// ROIAlign -> Linear -> ReLU over a list of boxes: the body of RoiEmbedding and UnionEmbedding.
// `who` names the extractor in errors.
template <int D, int Pool>
class RoiFc {
public:
    static_assert(D > 0 && Pool > 0);
    explicit RoiFc(const char* who) : who_(who) {}

    Eigen::Index dim() const { return D; }
    void setup(const SetupInfo& info, Rng& rng) {
        require(info.feature_channels > 0, who_, "needs a backbone (feature_channels is 0)");
        roi_ = cnn::RoiAlign({.output_height = Pool,
                              .output_width = Pool,
                              .spatial_scale = 1.0f / static_cast<float>(info.feature_stride),
                              .sampling_ratio = 2,
                              .aligned = true});
        fc_ = nn::Linear(Eigen::Index(Pool) * Pool * info.feature_channels, D, rng);
    }
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        fc_.visit_parameters(f, nn::join(prefix, "fc"));
    }
    // The ROI FC's forward in bf16 (inference; see nn::Linear::set_weight_precision).
    nn::Precision set_weight_precision(nn::Precision p) { return fc_.set_weight_precision(p); }
    void backward(const Context& ctx, const Matrix& grad) {
        const Matrix& d_crops = fc_.backward(relu_.backward(grad));
        if (ctx.feature_grad) roi_.backward(d_crops, *ctx.feature_grad);
    }

    struct Scratch {
        std::vector<cnn::RoiBox> rois;
        cnn::RoiAlign::Scratch roi;
        Matrix crops;
        nn::Linear::Scratch fc;
        Matrix out;
    };

protected:
    const Matrix& embed(const Context& ctx, std::span<const Box2D> boxes, std::span<const int> frames) {
        rois_.clear();
        for (std::size_t i = 0; i < boxes.size(); ++i) rois_.emplace_back(frames[i], boxes[i]);
        // Into the kept buffer (a frame's crops are ~100 MB at the paper's size: no fresh
        // allocation per call); in training the FC keeps a reference to it (nothing rewrites it
        // before backward), in inference nothing.
        roi_.forward(ctx.require_features(who_), rois_, crops_);
        return relu_.forward(fc_.forward(crops_, ctx.training ? nn::Keep::reference : nn::Keep::none));
    }
    const Matrix& embed(const Context& ctx, std::span<const Box2D> boxes, std::span<const int> frames,
                        Scratch& s) const {
        s.rois.clear();
        for (std::size_t i = 0; i < boxes.size(); ++i) s.rois.emplace_back(frames[i], boxes[i]);
        roi_.infer(ctx.require_features(who_), s.rois, s.crops, s.roi);
        return relu_.infer(fc_.infer(s.crops, s.fc), s.out);
    }

private:
    const char* who_;
    cnn::RoiAlign roi_;
    nn::Linear fc_;
    nn::ReLU relu_;
    std::vector<cnn::RoiBox> rois_;
    Matrix crops_;
};

}  // namespace detail

// NodeExtractor: a box's ROI feature, pooled Pool x Pool, embedded to D.
template <int D, int Pool = 7>
class RoiEmbedding : public detail::RoiFc<D, Pool> {
public:
    using Scratch = typename detail::RoiFc<D, Pool>::Scratch;
    RoiEmbedding() : detail::RoiFc<D, Pool>("RoiEmbedding") {}
    static std::string signature() { return "RoiEmbedding<" + std::to_string(D) + "," + std::to_string(Pool) + ">"; }
    const Matrix& forward(const Context& ctx, const NodeBoxes& nodes) { return this->embed(ctx, nodes.boxes, nodes.frames); }
    const Matrix& infer(const Context& ctx, const NodeBoxes& nodes, Scratch& s) const {
        return this->embed(ctx, nodes.boxes, nodes.frames, s);
    }
};

// EdgeExtractor: the ROI feature of the union box of target and reference, embedded to D.
template <int D, int Pool = 7>
class UnionEmbedding : public detail::RoiFc<D, Pool> {
public:
    static constexpr EdgeRows rows = EdgeRows::per_pair;
    UnionEmbedding() : detail::RoiFc<D, Pool>("UnionEmbedding") {}
    static std::string signature() { return "UnionEmbedding<" + std::to_string(D) + "," + std::to_string(Pool) + ">"; }
    const Matrix& forward(const Context& ctx) {
        pair_boxes(ctx.graph, boxes_, frames_);
        return this->embed(ctx, boxes_, frames_);
    }
    struct Scratch {
        std::vector<Box2D> boxes;
        std::vector<int> frames;
        typename detail::RoiFc<D, Pool>::Scratch net;
    };
    const Matrix& infer(const Context& ctx, Scratch& s) const {
        pair_boxes(ctx.graph, s.boxes, s.frames);
        return this->embed(ctx, s.boxes, s.frames, s.net);
    }

private:
    // The union box of every pair and the batch frame it lies in.
    static void pair_boxes(const graph::Graph& g, std::vector<Box2D>& boxes, std::vector<int>& frames) {
        graph::union_boxes(g, boxes);
        frames.clear();
        for (int t : g.pair_target) frames.push_back(g.target_frame[t]);
    }

    std::vector<Box2D> boxes_;
    std::vector<int> frames_;
};

}  // namespace r4d

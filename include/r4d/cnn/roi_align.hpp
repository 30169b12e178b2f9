#pragma once
// ROIAlign (Mask R-CNN's bilinear crop) with the exact semantics of torchvision.ops.roi_align
// (torchvision 0.14, CPU kernel), forward and backward, on channels-last feature maps.
//
// Semantics, as torchvision:
//   - a box (x1, y1, x2, y2) in input pixels maps to the feature map as v * spatial_scale - o,
//     with o = 0.5 when `aligned` (pixel centres) and 0 otherwise; without `aligned` the mapped
//     box is widened to at least 1 x 1 feature pixel (zero-size boxes become 1 x 1).
//   - the box is cut into output_height x output_width bins; each bin averages a grid of
//     sampling_ratio x sampling_ratio bilinear samples, or, when sampling_ratio <= 0, of
//     ceil(box_height / output_height) x ceil(box_width / output_width) samples (an aligned
//     zero-size box then has no samples and gives 0, never NaN).
//   - a sample with y < -1 or y > H or x < -1 or x > W contributes 0 (but still counts in the
//     average); otherwise y, x <= 0 are clamped to 0 and samples past the last row/column read it.
//   - boxes are not differentiated; backward gives the gradient w.r.t. the feature map.
//   - inverted boxes are not rejected (torchvision accepts them); Box2D never is inverted.
//
// Layout: features are r4d::Tensor4 {N, H, W, C}. The output has one row per box and
// output_height * output_width * C columns ordered (ph, pw, c): the channels-last flattening of
// the crop. torchvision flattens a crop [C, PH, PW] as (c, ph, pw); torchvision_column_order()
// gives the permutation that maps one order onto the other, used once at load time on trained
// FC weights (permute_torchvision_columns).
//
// Speed: the sampling plan (pixel offsets and bilinear weights of every bin) is computed once per
// box and reused for every channel. Bilinear weights factor into a row weight times a column
// weight, and torchvision's drop rule factors the same way, so a bin's samples merge exactly into
// one weight per distinct pixel: each pixel's C contiguous channels are read once per bin.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"

namespace r4d::cnn {

struct RoiAlignOptions {
    int output_height = 7;
    int output_width = 7;
    float spatial_scale = 1.0f;  // feature pixels per input pixel (1/16 for a stride-16 map)
    int sampling_ratio = -1;     // samples per bin side; <= 0: adaptive ceil(box size / output size)
    bool aligned = false;        // true: the half-pixel offset of torchvision's aligned=True
};

// One box in input-image pixels and the index of its image in the batch (torchvision's
// [K, 5] roi row: batch, x1, y1, x2, y2).
struct RoiBox {
    std::int64_t batch = 0;
    float x1 = 0, y1 = 0, x2 = 0, y2 = 0;

    RoiBox() = default;
    RoiBox(std::int64_t batch_, float x1_, float y1_, float x2_, float y2_)
        : batch(batch_), x1(x1_), y1(y1_), x2(x2_), y2(y2_) {}
    RoiBox(std::int64_t batch_, const Box2D& b)
        : RoiBox(batch_, static_cast<float>(b.x1()), static_cast<float>(b.y1()), static_cast<float>(b.x2()),
                 static_cast<float>(b.y2())) {}
};

// torchvision's list-of-boxes-per-image form: image i's boxes get batch index i, in order.
inline std::vector<RoiBox> rois_per_image(const std::vector<std::vector<Box2D>>& boxes) {
    std::vector<RoiBox> rois;
    for (std::size_t i = 0; i < boxes.size(); ++i)
        for (const Box2D& b : boxes[i]) rois.emplace_back(static_cast<std::int64_t>(i), b);
    return rois;
}

// perm[j] = torchvision's column of r4d's column j, for a crop of PH x PW x C:
// r4d j = (ph * PW + pw) * C + c, torchvision = (c * PH + ph) * PW + pw.
inline std::vector<Eigen::Index> torchvision_column_order(int output_height, int output_width, Eigen::Index channels) {
    std::vector<Eigen::Index> perm;
    perm.reserve(static_cast<std::size_t>(output_height * output_width * channels));
    for (int ph = 0; ph < output_height; ++ph)
        for (int pw = 0; pw < output_width; ++pw)
            for (Eigen::Index c = 0; c < channels; ++c)
                perm.push_back((c * output_height + ph) * output_width + pw);
    return perm;
}

// An FC weight [out, C*PH*PW] trained on torchvision's (c, ph, pw) crops, with its columns
// reordered to read r4d's (ph, pw, c) crops: result(:, j) = w(:, perm[j]).
template <class = void>  // lazy: compiled only in the units that use it
inline Matrix permute_torchvision_columns(const Matrix& w, int output_height, int output_width, Eigen::Index channels) {
    const auto perm = torchvision_column_order(output_height, output_width, channels);
    require(w.cols() == static_cast<Eigen::Index>(perm.size()), "permute_torchvision_columns", "weight ",
            shape_of(w), " does not have ", perm.size(), " = ", channels, " x ", output_height, " x ", output_width,
            " columns");
    Matrix out(w.rows(), w.cols());
    for (Eigen::Index j = 0; j < w.cols(); ++j) out.col(j) = w.col(perm[static_cast<std::size_t>(j)]);
    return out;
}

template <class = void>  // lazy: compiled only in the units that use it
class BasicRoiAlign {
public:
    explicit BasicRoiAlign(RoiAlignOptions options = {}) : opt_(options) {
        require(opt_.output_height > 0 && opt_.output_width > 0, "RoiAlign", "output size must be positive, got ",
                opt_.output_height, " x ", opt_.output_width);
        require(std::isfinite(opt_.spatial_scale) && opt_.spatial_scale > 0, "RoiAlign",
                "spatial_scale must be finite and positive, got ", opt_.spatial_scale);
    }

    const RoiAlignOptions& options() const { return opt_; }
    Eigen::Index bins() const { return Eigen::Index(opt_.output_height) * opt_.output_width; }
    Eigen::Index output_columns(Eigen::Index channels) const { return bins() * channels; }

private:
    // One (row or column) coordinate's merged samples: feature index and summed weight.
    using Taps = std::vector<std::pair<int, double>>;

    struct Plan {
        std::array<std::size_t, 4> shape{};
        Eigen::Index channels = 0;
        std::size_t boxes = 0;
        std::vector<std::size_t> bin_begin;  // taps of bin b: [bin_begin[b], bin_begin[b + 1])
        std::vector<std::int64_t> offset;    // float offset of the pixel's first channel
        std::vector<float> weight;           // bilinear weight / sample count
    };

public:
    // The sampling plan of a call and its buffers (kept, so that planning again allocates
    // nothing): the layer's own for forward/backward, one per thread for infer.
    struct Scratch {
        Plan plan;
        std::vector<Taps> row_taps, col_taps;  // one per output row / column
    };

    // [K, PH * PW * C] crops of `features` ({N, H, W, C}) into `out` (resized only when its
    // shape changes: a frame's buffer lives across calls); keeps the sampling plan for backward.
    void forward(const Tensor4& features, std::span<const RoiBox> boxes, Matrix& out) {
        infer(features, boxes, out, scratch_);
    }
    // The same, with the plan in the caller's scratch: const, thread-safe with one per thread.
    void infer(const Tensor4& features, std::span<const RoiBox> boxes, Matrix& out, Scratch& s) const {
        make_plan(features, boxes, s);
        const Plan& plan = s.plan;
        const Eigen::Index c = plan.channels;
        resize(out, static_cast<Eigen::Index>(boxes.size()), output_columns(c));
        out.setZero();
        const float* in = features.data();
        float* o = out.data();
        for (std::size_t bin = 0; bin + 1 < plan.bin_begin.size(); ++bin, o += c) {
            for (std::size_t t = plan.bin_begin[bin]; t < plan.bin_begin[bin + 1]; ++t) {
                const float* f = in + plan.offset[t];
                const float w = plan.weight[t];
                for (Eigen::Index k = 0; k < c; ++k) o[k] += w * f[k];
            }
        }
    }
    Matrix forward(const Tensor4& features, std::span<const RoiBox> boxes) {
        Matrix out;
        forward(features, boxes, out);
        return out;
    }
    Matrix forward(const Tensor4& features, const std::vector<RoiBox>& boxes) {
        return forward(features, std::span<const RoiBox>(boxes));
    }

    // Adds dL/dfeatures of the last forward into grad_features (the forward's feature shape;
    // several crops of one map accumulate into one gradient).
    void backward(const Matrix& grad_output, Tensor4& grad_features) const {
        const Plan& plan = scratch_.plan;
        const Eigen::Index c = plan.channels;
        const Eigen::Index k = static_cast<Eigen::Index>(plan.boxes);
        require(grad_output.rows() == k && grad_output.cols() == output_columns(c), "RoiAlign::backward",
                "gradient ", shape_of(grad_output), " does not match the forward's output ",
                r4d::shape_string(k, output_columns(c)));
        require(grad_features.shape() == plan.shape, "RoiAlign::backward",
                "feature gradient shape does not match the forward's feature map");
        float* g = grad_features.data();
        const float* d = grad_output.data();
        for (std::size_t bin = 0; bin + 1 < plan.bin_begin.size(); ++bin, d += c) {
            for (std::size_t t = plan.bin_begin[bin]; t < plan.bin_begin[bin + 1]; ++t) {
                float* f = g + plan.offset[t];
                const float w = plan.weight[t];
                for (Eigen::Index j = 0; j < c; ++j) f[j] += w * d[j];
            }
        }
    }
    Tensor4 backward(const Matrix& grad_output) const {
        Tensor4 grad = Tensor4::from_shape(scratch_.plan.shape);
        grad.fill(0.0f);
        backward(grad_output, grad);
        return grad;
    }

private:
    // torchvision's bilinear rule along one axis for `grid` samples starting at `start` with bin
    // size `bin`, in float as torchvision computes them; returns the merged (index, weight) taps.
    static void axis_taps(float start, float bin, int index, int grid, int size, Taps& taps) {
        taps.clear();
        auto add = [&](int i, double w) {
            if (w == 0.0) return;
            for (auto& t : taps)
                if (t.first == i) {
                    t.second += w;
                    return;
                }
            taps.emplace_back(i, w);
        };
        for (int s = 0; s < grid; ++s) {
            float v = start + static_cast<float>(index) * bin +
                      static_cast<float>(s + .5f) * bin / static_cast<float>(grid);
            if (v < -1.0f || v > static_cast<float>(size)) continue;  // dropped sample
            if (v <= 0) v = 0;
            int low = static_cast<int>(v);
            int high;
            if (low >= size - 1) {
                high = low = size - 1;
                v = static_cast<float>(low);
            } else {
                high = low + 1;
            }
            const float l = v - static_cast<float>(low);
            add(low, 1.0 - static_cast<double>(l));
            add(high, static_cast<double>(l));
        }
    }

    void make_plan(const Tensor4& features, std::span<const RoiBox> boxes, Scratch& scratch) const {
        constexpr const char* where = "RoiAlign::forward";
        const auto& s = features.shape();
        const std::int64_t n = static_cast<std::int64_t>(s[0]);
        const int h = static_cast<int>(s[1]), w = static_cast<int>(s[2]);
        const Eigen::Index c = static_cast<Eigen::Index>(s[3]);
        require(h > 0 && w > 0 && c > 0, where, "empty feature map {", s[0], ", ", s[1], ", ", s[2], ", ", s[3], "}");
        const int ph_n = opt_.output_height, pw_n = opt_.output_width;

        Plan& plan = scratch.plan;
        plan.shape = {s[0], s[1], s[2], s[3]};
        plan.channels = c;
        plan.boxes = boxes.size();
        plan.bin_begin.assign(1, 0);
        plan.offset.clear();
        plan.weight.clear();
        auto& rows = scratch.row_taps;
        auto& cols = scratch.col_taps;
        rows.resize(static_cast<std::size_t>(ph_n));
        cols.resize(static_cast<std::size_t>(pw_n));

        for (std::size_t k = 0; k < boxes.size(); ++k) {
            const RoiBox& b = boxes[k];
            require(std::isfinite(b.x1) && std::isfinite(b.y1) && std::isfinite(b.x2) && std::isfinite(b.y2), where,
                    "box ", k, " has a non-finite corner (", b.x1, ", ", b.y1, ", ", b.x2, ", ", b.y2, ")");
            require(b.batch >= 0 && b.batch < n, where, "box ", k, " refers to image ", b.batch,
                    " of a batch of ", n);

            const float offset = opt_.aligned ? 0.5f : 0.0f;
            const float x0 = b.x1 * opt_.spatial_scale - offset, y0 = b.y1 * opt_.spatial_scale - offset;
            float roi_w = b.x2 * opt_.spatial_scale - offset - x0;
            float roi_h = b.y2 * opt_.spatial_scale - offset - y0;
            if (!opt_.aligned) {  // torchvision forces malformed boxes to 1 x 1
                roi_w = std::max(roi_w, 1.0f);
                roi_h = std::max(roi_h, 1.0f);
            }
            const float bin_h = roi_h / static_cast<float>(ph_n), bin_w = roi_w / static_cast<float>(pw_n);
            const int grid_h = opt_.sampling_ratio > 0 ? opt_.sampling_ratio
                                                       : static_cast<int>(std::ceil(roi_h / static_cast<float>(ph_n)));
            const int grid_w = opt_.sampling_ratio > 0 ? opt_.sampling_ratio
                                                       : static_cast<int>(std::ceil(roi_w / static_cast<float>(pw_n)));
            const double count = std::max(grid_h * grid_w, 1);

            for (int p = 0; p < ph_n; ++p) axis_taps(y0, bin_h, p, grid_h, h, rows[static_cast<std::size_t>(p)]);
            for (int p = 0; p < pw_n; ++p) axis_taps(x0, bin_w, p, grid_w, w, cols[static_cast<std::size_t>(p)]);
            const std::int64_t image = b.batch * h;
            for (const Taps& row : rows) {
                for (const Taps& col : cols) {
                    for (const auto& [y, wy] : row)
                        for (const auto& [x, wx] : col) {
                            plan.offset.push_back(((image + y) * w + x) * c);
                            plan.weight.push_back(static_cast<float>(wy * wx / count));
                        }
                    plan.bin_begin.push_back(plan.offset.size());
                }
            }
        }
    }

    RoiAlignOptions opt_;
    Scratch scratch_;  // forward's plan, read by backward
};
using RoiAlign = BasicRoiAlign<>;

}  // namespace r4d::cnn

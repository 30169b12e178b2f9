#pragma once
// Conv2d on channels-last maps as im2col + one Eigen GEMM per block of output rows.
//
// With x = {N, H, W, Cin}, the im2col matrix has one row per output pixel (n, oy, ox) and the
// columns (ky, kx, ci); times the GEMM weight [(k*k*Cin) x Cout] it gives the output {N, OH, OW,
// Cout} directly, with no transposition. A 1x1, stride-1, unpadded convolution needs no im2col:
// the input is the matrix. Rows are processed in blocks of about 4 MB of im2col so that the block,
// the GEMM output and the epilogue (bias, residual, ReLU) stay in cache, and no buffer is
// reallocated while input shapes stay the same.
//
// Parameters (the rule shared with the weight files): `weight.value` holds PyTorch's logical
// tensor [Cout, Cin, k, k] flattened row-major (a [Cout x Cin*k*k] matrix), `weight.shape` =
// {Cout, Cin, k, k}; `bias` (optional) is [Cout]. The layer keeps its own GEMM copy of the
// weight, permuted to [(ky, kx, ci) x Cout]:
//   - unfolded (the default): every forward re-permutes it from `weight.value` into the kept
//     buffer, so loading weights or an optimiser step needs no extra call (the permutation reads
//     the weights once: ~1 % of a convolution's time at training sizes);
//   - folded (eval fast path): fold(scale, shift) bakes a following BatchNorm's affine into the
//     copy (W' = W * scale per output channel, b' = b * scale + shift); it stays until unfold().
//     After changing weights of a folded layer, fold again.
// Gradients are accumulated into weight.grad / bias.grad in the Parameter layout.
// Inputs are checked for shape; finiteness is checked where maps enter the network (ResNet).
//
// Training engine (set_engine): Engine::reference is the code above; Engine::onednn (a build with
// oneDNN) runs a training-mode forward and both gradients as oneDNN's convolution primitives on the
// same NHWC buffers (no im2col or col2im), in fp32; the weights are reordered into its layout on
// every forward, since an optimiser step changes them. It agrees with the reference to float
// rounding (tests/cnn/onednn.cpp); infer() and folded layers always run the reference. On
// oneDNN the training may also run in bf16 (set_engine's precision): the input and the output
// gradient are converted to bf16 copies and the weights to bf16 in oneDNN's layout; sums, outputs
// and every gradient stay fp32 (mixed precision: the parameters, the optimiser and BatchNorm are
// fp32). A strided or padded 1x1 layer gathers the pixels its output reads (every stride-th, zeros
// for the padding) and runs oneDNN's unit-stride primitives on them. oneDNN's own route for it, the
// "rtus" 1x1 backward kernels, writes past its workspace with NHWC input and fewer than 16 input
// channels (uxlfoundation/oneDNN#6035, open): in Debian 12's oneDNN 2.6 the ResNet downsample of
// the width-8 trunks got wrong weight gradients and corrupted the heap (a crash in training at
// 640 x 192; tests/cnn/onednn.cpp).
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/random.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/keep.hpp"
#include "r4d/nn/linear.hpp"
#include "r4d/nn/onednn.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::cnn {

// Optional element-wise steps fused into the convolution's output pass: y = relu(conv(x) + b + r).
struct Epilogue {
    const Tensor4* residual = nullptr;  // same shape as the output
    bool relu = false;
};

// What a training forward keeps of its input for backward (nn/keep.hpp).
using nn::Keep;

// PyTorch's output size of a convolution or pooling window along one axis.
inline std::int64_t window_output_size(std::int64_t in, int kernel, int stride, int padding, int dilation) {
    return (in + 2 * padding - dilation * (kernel - 1) - 1) / stride + 1;
}

inline std::string shape_string(const Tensor4& t) {
    return "{" + std::to_string(t.shape(0)) + ", " + std::to_string(t.shape(1)) + ", " + std::to_string(t.shape(2)) +
           ", " + std::to_string(t.shape(3)) + "}";
}

struct ConvOptions {
    int stride = 1;
    int padding = 0;
    int dilation = 1;
    bool bias = false;
};

template <class = void>  // lazy: compiled only in the units that use it
class BasicConv2d {
public:
    using Options = ConvOptions;

    nn::Parameter weight;  // [Cout, Cin, k, k] (PyTorch order), value [Cout x Cin*k*k]
    nn::Parameter bias;    // [Cout], value [1 x Cout]; empty when the layer has no bias

    BasicConv2d() = default;
    BasicConv2d(int in_channels, int out_channels, int kernel, Options options = {})
        : weight(std::vector<std::int64_t>{out_channels, in_channels, kernel, kernel}, out_channels,
                 static_cast<Eigen::Index>(in_channels) * kernel * kernel),
          cin_(in_channels), cout_(out_channels), k_(kernel), opt_(options) {
        require(in_channels > 0 && out_channels > 0 && kernel > 0 && options.stride > 0 && options.padding >= 0 &&
                    options.dilation > 0,
                "Conv2d", "invalid configuration: in ", in_channels, ", out ", out_channels, ", kernel ", kernel,
                ", stride ", options.stride, ", padding ", options.padding, ", dilation ", options.dilation);
        if (options.bias) bias = nn::Parameter(std::vector<std::int64_t>{out_channels}, 1, out_channels);
    }

    int in_channels() const { return cin_; }
    int out_channels() const { return cout_; }
    int kernel() const { return k_; }
    const Options& options() const { return opt_; }
    bool has_bias() const { return opt_.bias; }
    bool folded() const { return run_.folded; }

    // What one call computes with: the GEMM copy of the weight (and the fold baked into it), the
    // input geometry, the im2col block and the output. The layer keeps its own for forward and
    // backward; infer takes the caller's, one per thread.
    struct Scratch {
        bool folded = false;
        std::int64_t n = 0, h = 0, w = 0, oh = 0, ow = 0;
        Matrix gemm_weight;  // [(k*k*Cin) x Cout]
        RowVector gemm_bias;
        Matrix col;          // im2col block, reused
        Tensor4 out;
    };

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(nn::join(prefix, "weight"), weight);
        if (opt_.bias) f(nn::join(prefix, "bias"), bias);
    }

    // Training keeps the input for backward (forward's Keep); evaluation does not.
    void train(bool on) { training_ = on; }
    bool training() const { return training_; }

    // The code of a training-mode forward and of backward (see the top). oneDNN needs a build with
    // it; bf16 (products of bf16 activations and weights, fp32 sums, outputs and gradients) needs
    // oneDNN and a CPU with bf16 products (onednn::bf16_supported).
    void set_engine(nn::Engine e, nn::Precision p = nn::Precision::fp32) {
        require(e == nn::Engine::reference || onednn::available(), "Conv2d::set_engine",
                "this build has no oneDNN (CMake option R4D_ONEDNN)");
        require(p == nn::Precision::fp32 || (e == nn::Engine::onednn && onednn::bf16_supported()), "Conv2d::set_engine",
                "bf16 training needs the oneDNN engine and a CPU with bf16 products (AVX512_BF16 or AMX)");
        engine_ = e;
        precision_ = p;
    }
    nn::Engine engine() const { return engine_; }
    nn::Precision precision() const { return precision_; }

    // torchvision ResNet's initialisation: kaiming normal, fan_out, gain sqrt(2); zero bias.
    void init_kaiming(Rng& rng) {
        const double std = std::sqrt(2.0 / (static_cast<double>(cout_) * k_ * k_));
        for (Eigen::Index i = 0; i < weight.value.size(); ++i) weight.value.data()[i] = float(rng.normal(0.0, std));
        if (opt_.bias) bias.value.setZero();
    }

    // Bakes y = conv(x) * scale + shift (per output channel) into the GEMM copy (the layer's own,
    // or a scratch's for infer).
    void fold(const Vector& scale, const Vector& shift) { fold(scale, shift, run_); }
    void fold(const Vector& scale, const Vector& shift, Scratch& s) const {
        require(scale.size() == cout_ && shift.size() == cout_, "Conv2d::fold", "scale/shift of size ", scale.size(),
                "/", shift.size(), " for ", cout_, " output channels");
        permute_weight(s.gemm_weight);
        s.gemm_weight = s.gemm_weight * scale.asDiagonal();
        s.gemm_bias = opt_.bias ? RowVector(bias.value.row(0).cwiseProduct(scale.transpose()) + shift.transpose())
                                : RowVector(shift.transpose());
        s.folded = true;
    }
    void unfold() { run_.folded = false; }

    const Tensor4& forward(const Tensor4& x, const Epilogue& epilogue = {}, Keep keep = Keep::copy) {
        if (training_) input_.keep(x, keep);
#ifdef R4D_HAVE_ONEDNN
        if (engine_ == nn::Engine::onednn && training_ && !run_.folded) return dnnl_forward(x, epilogue);
#endif
        return infer(x, epilogue, run_);
    }
    // forward with the caller's scratch (folded or not, as its last fold left it), caching nothing:
    // const, thread-safe with one Scratch per thread. Returns s.out.
    const Tensor4& infer(const Tensor4& x, const Epilogue& epilogue, Scratch& s) const {
        size_output(x, epilogue, s);
        if (!s.folded) {
            permute_weight(s.gemm_weight);
            if (opt_.bias) s.gemm_bias = bias.value.row(0);
        }
        const bool add_bias = s.folded || opt_.bias;

        for_each_block(s, [&](Eigen::Index r0, Eigen::Index rows) {
            MatrixMap y(s.out.data() + r0 * cout_, rows, cout_);
            with_block_input(x, r0, rows, s, [&](const auto& a) { y.noalias() = a * s.gemm_weight; });
            if (add_bias) y.rowwise() += s.gemm_bias;
            if (epilogue.residual) y += ConstMatrixMap(epilogue.residual->data() + r0 * cout_, rows, cout_);
            if (epilogue.relu) y = y.cwiseMax(0.0f);
        });
        return s.out;
    }

    // Accumulates weight.grad (unless frozen) and bias.grad; returns dL/dx when input_grad is set
    // (the stem of a network skips it), else an empty tensor.
    const Tensor4& backward(const Tensor4& grad_out, bool input_grad = true) {
        require(training_ && input_.held() && input().size() > 0 && !run_.folded, "Conv2d::backward",
                "needs a forward in training mode (unfolded, keeping its input) first");
        require(grad_out.shape() == run_.out.shape(), "Conv2d::backward", "gradient ", shape_string(grad_out),
                " differs from the output ", shape_string(run_.out));
        const bool weight_grad = !weight.frozen;
#ifdef R4D_HAVE_ONEDNN
        if (engine_ == nn::Engine::onednn) return dnnl_backward(grad_out, input_grad, weight_grad);
#endif
        if (weight_grad) set_zero(grad_gemm_, run_.gemm_weight.rows(), cout_);
        if (input_grad) {
            dx_.resize(input().shape());
            if (!pointwise()) dx_.fill(0.0f);
        } else {
            dx_.resize({0, 0, 0, 0});
        }
        for_each_block(run_, [&](Eigen::Index r0, Eigen::Index rows) {
            ConstMatrixMap dy(grad_out.data() + r0 * cout_, rows, cout_);
            if (weight_grad)
                with_block_input(input(), r0, rows, run_,
                                 [&](const auto& a) { grad_gemm_.noalias() += a.transpose() * dy; });
            if (!input_grad) return;
            if (pointwise()) {
                MatrixMap(dx_.data() + r0 * cin_, rows, cin_).noalias() = dy * run_.gemm_weight.transpose();
            } else {
                auto dcol = run_.col.topRows(rows);
                dcol.noalias() = dy * run_.gemm_weight.transpose();
                col2im_add(r0, rows);
            }
        });
        if (weight_grad) unpermute_add(grad_gemm_, weight.grad);
        if (opt_.bias && !bias.frozen)
            bias.grad.row(0) +=
                ConstMatrixMap(grad_out.data(), static_cast<Eigen::Index>(grad_out.size() / cout_), cout_)
                    .colwise()
                    .sum();
        return dx_;
    }

    const Tensor4& output() const { return run_.out; }
    // Multiply-adds x 2 of the last forward's GEMMs.
    double last_forward_flops() const { return 2.0 * double(run_.n * run_.oh * run_.ow) * double(depth()) * cout_; }

private:
    // About 4 MB of im2col per block (at least 256 rows, so the GEMM stays efficient).
    static constexpr Eigen::Index kBlockFloats = Eigen::Index(1) << 20;

    bool pointwise() const { return k_ == 1 && opt_.stride == 1 && opt_.padding == 0; }
    bool gathers() const { return k_ == 1 && !pointwise(); }  // on oneDNN (see the top)

    // gathered_ = the input pixels a 1x1 layer's output reads, {N, OH, OW, Cin}; scatter_add is its adjoint.
    template <class F>
    void for_each_gathered_pixel(F&& f) const {
        for (std::int64_t n = 0; n < run_.n; ++n)
            for (std::int64_t oy = 0; oy < run_.oh; ++oy)
                for (std::int64_t ox = 0; ox < run_.ow; ++ox) {
                    const std::int64_t y = oy * opt_.stride - opt_.padding, x = ox * opt_.stride - opt_.padding;
                    const bool inside = y >= 0 && y < run_.h && x >= 0 && x < run_.w;
                    f(((n * run_.oh + oy) * run_.ow + ox) * cin_, inside ? ((n * run_.h + y) * run_.w + x) * cin_ : -1);
                }
    }
    void gather(const Tensor4& x) {
        gathered_.resize({std::size_t(run_.n), std::size_t(run_.oh), std::size_t(run_.ow), std::size_t(cin_)});
        for_each_gathered_pixel([&](std::int64_t to, std::int64_t from) {
            if (from < 0) std::fill_n(gathered_.data() + to, cin_, 0.0f);
            else std::copy_n(x.data() + from, cin_, gathered_.data() + to);
        });
    }
    void scatter_add(const Tensor4& g, Tensor4& dx) const {
        for_each_gathered_pixel([&](std::int64_t from, std::int64_t to) {
            if (to >= 0)
                for (int c = 0; c < cin_; ++c) dx.data()[to + c] += g.data()[from + c];
        });
    }

    // Checks x (and the residual) and sets s's geometry and output size for it.
    void size_output(const Tensor4& x, const Epilogue& epilogue, Scratch& s) const {
        require(x.shape(3) == static_cast<std::size_t>(cin_), "Conv2d::forward", "input ", shape_string(x), " has ",
                x.shape(3), " channels, the layer expects ", cin_);
        s.n = static_cast<std::int64_t>(x.shape(0));
        s.h = static_cast<std::int64_t>(x.shape(1));
        s.w = static_cast<std::int64_t>(x.shape(2));
        s.oh = window_output_size(s.h, k_, opt_.stride, opt_.padding, opt_.dilation);
        s.ow = window_output_size(s.w, k_, opt_.stride, opt_.padding, opt_.dilation);
        require(s.oh > 0 && s.ow > 0, "Conv2d::forward", "input ", shape_string(x), " is smaller than the ", k_, "x",
                k_, " window (dilation ", opt_.dilation, ", padding ", opt_.padding, ")");
        s.out.resize({std::size_t(s.n), std::size_t(s.oh), std::size_t(s.ow), std::size_t(cout_)});
        if (epilogue.residual)
            require(epilogue.residual->shape() == s.out.shape(), "Conv2d::forward", "residual ",
                    shape_string(*epilogue.residual), " differs from the output ", shape_string(s.out));
    }
    void check_weight() const {
        require(weight.value.rows() == cout_ && weight.value.cols() == depth(), "Conv2d", "weight value ",
                shape_of(weight.value), " should be [", cout_, " x ", depth(), "]");
    }
    Eigen::Index depth() const { return static_cast<Eigen::Index>(k_) * k_ * cin_; }

    template <class F>
    void for_each_block(Scratch& sc, F&& f) const {
        const Eigen::Index total = sc.n * sc.oh * sc.ow;
        const Eigen::Index block = std::min(total, std::max<Eigen::Index>(256, kBlockFloats / depth()));
        if (!pointwise() && (sc.col.rows() < block || sc.col.cols() != depth())) resize(sc.col, block, depth());
        for (Eigen::Index r0 = 0; r0 < total; r0 += block) f(r0, std::min(block, total - r0));
    }

    // Calls f with the GEMM's left operand for output rows [r0, r0 + rows): the input itself
    // (pointwise) or the im2col block.
    template <class F>
    void with_block_input(const Tensor4& x, Eigen::Index r0, Eigen::Index rows, Scratch& sc, F&& f) const {
        if (pointwise()) {
            f(ConstMatrixMap(x.data() + r0 * cin_, rows, cin_));
        } else {
            im2col(x, r0, rows, sc);
            f(sc.col.topRows(rows));
        }
    }

    void im2col(const Tensor4& x, Eigen::Index r0, Eigen::Index rows, Scratch& sc) const {
        const std::int64_t s = opt_.stride, p = opt_.padding, d = opt_.dilation, c = cin_, k = k_;
        const std::int64_t ih = sc.h, iw = sc.w, oh = sc.oh, ow = sc.ow;
        for (Eigen::Index r = 0; r < rows; ++r) {
            const std::int64_t pix = r0 + r, n = pix / (oh * ow), oy = (pix / ow) % oh, ox = pix % ow;
            float* dst = sc.col.data() + r * depth();
            const float* img = x.data() + n * ih * iw * c;
            const std::int64_t ix0 = ox * s - p;
            for (std::int64_t ky = 0; ky < k; ++ky, dst += k * c) {
                const std::int64_t iy = oy * s - p + ky * d;
                if (iy < 0 || iy >= ih) {
                    std::fill(dst, dst + k * c, 0.0f);
                    continue;
                }
                const float* row = img + iy * iw * c;
                if (d == 1 && ix0 >= 0 && ix0 + k <= iw) {  // the window's row is contiguous in NHWC
                    std::memcpy(dst, row + ix0 * c, sizeof(float) * std::size_t(k * c));
                    continue;
                }
                for (std::int64_t kx = 0; kx < k; ++kx) {
                    const std::int64_t ix = ix0 + kx * d;
                    if (ix < 0 || ix >= iw)
                        std::fill(dst + kx * c, dst + (kx + 1) * c, 0.0f);
                    else
                        std::memcpy(dst + kx * c, row + ix * c, sizeof(float) * std::size_t(c));
                }
            }
        }
    }

    // dx += col2im(col_ rows [0, rows)): the transpose of im2col.
    void col2im_add(Eigen::Index r0, Eigen::Index rows) {
        const std::int64_t s = opt_.stride, p = opt_.padding, d = opt_.dilation, c = cin_, k = k_;
        const std::int64_t ih = run_.h, iw = run_.w, oh = run_.oh, ow = run_.ow;
        for (Eigen::Index r = 0; r < rows; ++r) {
            const std::int64_t pix = r0 + r, n = pix / (oh * ow), oy = (pix / ow) % oh, ox = pix % ow;
            const float* src = run_.col.data() + r * depth();
            float* img = dx_.data() + n * ih * iw * c;
            for (std::int64_t ky = 0; ky < k; ++ky) {
                const std::int64_t iy = oy * s - p + ky * d;
                for (std::int64_t kx = 0; kx < k; ++kx, src += c) {
                    const std::int64_t ix = ox * s - p + kx * d;
                    if (iy < 0 || iy >= ih || ix < 0 || ix >= iw) continue;
                    float* dst = img + (iy * iw + ix) * c;
                    for (std::int64_t ci = 0; ci < c; ++ci) dst[ci] += src[ci];
                }
            }
        }
    }

    // gemm[(ky*k + kx)*Cin + ci, co] = weight[co, ci, ky, kx]
    void permute_weight(Matrix& gemm) const {
        check_weight();
        resize(gemm, depth(), cout_);
        for (int co = 0; co < cout_; ++co) {
            const float* src = weight.value.data() + co * depth();
            for (int ci = 0; ci < cin_; ++ci)
                for (int ky = 0; ky < k_; ++ky)
                    for (int kx = 0; kx < k_; ++kx) gemm((ky * k_ + kx) * cin_ + ci, co) = *src++;
        }
    }

    void unpermute_add(const Matrix& g, Matrix& dst) const {
        for (int co = 0; co < cout_; ++co) {
            float* out = dst.data() + co * depth();
            for (int ci = 0; ci < cin_; ++ci)
                for (int ky = 0; ky < k_; ++ky)
                    for (int kx = 0; kx < k_; ++kx) *out++ += g((ky * k_ + kx) * cin_ + ci, co);
        }
    }

#ifdef R4D_HAVE_ONEDNN
    // oneDNN's primitives for one input shape and thread count, and the weights in their layouts.
    struct Dnnl {
        std::int64_t n = -1, h = 0, w = 0;
        int threads = 0;
        bool residual = false, relu = false, bf16 = false;
        dnnl::memory::desc src, dst, user_weights, bias;
        // What the convolution reads: src and diff_dst themselves in fp32, bf16 copies in bf16.
        dnnl::memory::desc conv_src, conv_diff_dst;
        dnnl::memory low_src, low_diff_dst;
        dnnl::convolution_forward forward;
        dnnl::convolution_backward_data backward_data;
        dnnl::convolution_backward_weights backward_weights;
        dnnl::memory forward_weights, data_weights, diff_weights, diff_bias, bias_memory;
        bool data_reorder = false, diff_reorder = false;
        // The layout conversions of every step, made once: the weights into the forward's and the
        // backward data's layouts, the weight gradient back to oihw, the bf16 copies.
        dnnl::reorder to_forward_weights, to_data_weights, to_plain_diff, to_low_src, to_low_diff_dst;
        dnnl::stream stream;
    };

    void dnnl_prepare(const Tensor4& x, const Epilogue& epilogue) {
        using dt = dnnl::memory::data_type;
        using tag = dnnl::memory::format_tag;
        const std::int64_t n = std::int64_t(x.shape(0)), h = std::int64_t(x.shape(1)), w = std::int64_t(x.shape(2));
        Dnnl& d = dnnl_;
        const bool bf16 = precision_ == nn::Precision::bf16;
        if (d.n == n && d.h == h && d.w == w && d.threads == nn::threads() && d.residual == bool(epilogue.residual) &&
            d.relu == epilogue.relu && d.bf16 == bf16)
            return;
        nn::ThreadScope threads;  // oneDNN fixes a primitive's thread count when it is made
        dnnl::engine& eng = onednn::cpu_engine();
        const std::int64_t oh = run_.oh, ow = run_.ow;
        const std::int64_t sh = gathers() ? oh : h, sw = gathers() ? ow : w;  // what the primitives read
        d = Dnnl{};
        d.n = n, d.h = h, d.w = w, d.threads = nn::threads(), d.residual = bool(epilogue.residual), d.relu = epilogue.relu;
        d.bf16 = bf16;
        const dt act = bf16 ? dt::bf16 : dt::f32;
        d.src = dnnl::memory::desc({n, cin_, sh, sw}, dt::f32, tag::nhwc);
        d.dst = dnnl::memory::desc({n, cout_, oh, ow}, dt::f32, tag::nhwc);
        d.conv_src = dnnl::memory::desc({n, cin_, sh, sw}, act, tag::nhwc);
        d.conv_diff_dst = dnnl::memory::desc({n, cout_, oh, ow}, act, tag::nhwc);
        if (bf16) d.low_src = dnnl::memory(d.conv_src, eng), d.low_diff_dst = dnnl::memory(d.conv_diff_dst, eng);
        d.user_weights = dnnl::memory::desc({cout_, cin_, k_, k_}, dt::f32, tag::oihw);
        d.bias = dnnl::memory::desc({cout_}, dt::f32, tag::a);
        const dnnl::memory::desc any_weights({cout_, cin_, k_, k_}, act, tag::any);
        const dnnl::memory::desc any_diff_weights({cout_, cin_, k_, k_}, dt::f32, tag::any);
        const int unit_stride = gathers() ? 1 : opt_.stride, padding = gathers() ? 0 : opt_.padding;
        const dnnl::memory::dims stride{unit_stride, unit_stride}, dilation{opt_.dilation - 1, opt_.dilation - 1},
            pad{padding, padding};
        const auto direct = dnnl::algorithm::convolution_direct;
        const auto fd = opt_.bias ? dnnl::convolution_forward::desc(dnnl::prop_kind::forward_training, direct, d.conv_src,
                                                                    any_weights, d.bias, d.dst, stride, dilation, pad, pad)
                                  : dnnl::convolution_forward::desc(dnnl::prop_kind::forward_training, direct, d.conv_src,
                                                                    any_weights, d.dst, stride, dilation, pad, pad);
        dnnl::post_ops ops;
        if (epilogue.residual) ops.append_sum(1.0f);
        if (epilogue.relu) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_relu, 0.0f, 0.0f);
        dnnl::primitive_attr attr;
        attr.set_post_ops(ops);
        const dnnl::convolution_forward::primitive_desc fpd(fd, attr, eng);
        d.forward = dnnl::convolution_forward(fpd);
        d.forward_weights = dnnl::memory(fpd.weights_desc(), eng);
        if (opt_.bias) d.bias_memory = dnnl::memory(d.bias, eng);

        const dnnl::convolution_backward_data::desc bd(direct, d.src, any_weights, d.conv_diff_dst, stride, dilation, pad,
                                                       pad);
        const dnnl::convolution_backward_data::primitive_desc bpd(bd, eng, fpd);
        d.backward_data = dnnl::convolution_backward_data(bpd);
        d.data_reorder = bpd.weights_desc() != fpd.weights_desc();
        d.data_weights = d.data_reorder ? dnnl::memory(bpd.weights_desc(), eng) : d.forward_weights;

        const auto wd = opt_.bias ? dnnl::convolution_backward_weights::desc(direct, d.conv_src, any_diff_weights, d.bias,
                                                                             d.conv_diff_dst, stride, dilation, pad, pad)
                                  : dnnl::convolution_backward_weights::desc(direct, d.conv_src, any_diff_weights,
                                                                             d.conv_diff_dst, stride, dilation, pad, pad);
        const dnnl::convolution_backward_weights::primitive_desc wpd(wd, eng, fpd);
        d.backward_weights = dnnl::convolution_backward_weights(wpd);
        d.diff_reorder = wpd.diff_weights_desc() != d.user_weights;
        d.diff_weights = dnnl::memory(wpd.diff_weights_desc(), eng);
        if (opt_.bias) d.diff_bias = dnnl::memory(d.bias, eng);
        const auto reorder = [&](const dnnl::memory::desc& from, const dnnl::memory::desc& to) {
            return dnnl::reorder(dnnl::reorder::primitive_desc(eng, from, eng, to));
        };
        d.to_forward_weights = reorder(d.user_weights, fpd.weights_desc());
        if (d.data_reorder) d.to_data_weights = reorder(d.user_weights, bpd.weights_desc());
        if (d.diff_reorder) d.to_plain_diff = reorder(wpd.diff_weights_desc(), d.user_weights);
        if (bf16) d.to_low_src = reorder(d.src, d.conv_src), d.to_low_diff_dst = reorder(d.dst, d.conv_diff_dst);
        d.stream = dnnl::stream(eng);
    }

    const Tensor4& dnnl_forward(const Tensor4& x, const Epilogue& epilogue) {
        Scratch& s = run_;
        size_output(x, epilogue, s);
        if (epilogue.residual)  // the sum post-op adds to it
            std::copy(epilogue.residual->data(), epilogue.residual->data() + s.out.size(), s.out.data());
        check_weight();
        dnnl_prepare(x, epilogue);
        nn::ThreadScope threads;
        Dnnl& d = dnnl_;
        dnnl::engine& eng = onednn::cpu_engine();
        dnnl::memory user(d.user_weights, eng, const_cast<float*>(weight.value.data()));
        d.to_forward_weights.execute(d.stream, user, d.forward_weights);
        if (gathers()) gather(x);
        dnnl::memory src(d.src, eng, const_cast<float*>(gathers() ? gathered_.data() : x.data())),
            dst(d.dst, eng, s.out.data());
        if (d.bf16) d.to_low_src.execute(d.stream, src, d.low_src);  // kept for backward
        std::unordered_map<int, dnnl::memory> args{{DNNL_ARG_SRC, d.bf16 ? d.low_src : src},
                                                   {DNNL_ARG_WEIGHTS, d.forward_weights}, {DNNL_ARG_DST, dst}};
        if (opt_.bias) {
            std::copy(bias.value.data(), bias.value.data() + cout_, static_cast<float*>(d.bias_memory.get_data_handle()));
            args[DNNL_ARG_BIAS] = d.bias_memory;
        }
        d.forward.execute(d.stream, args);
        d.stream.wait();
        return s.out;
    }

    const Tensor4& dnnl_backward(const Tensor4& grad_out, bool input_grad, bool weight_grad) {
        nn::ThreadScope threads;
        Dnnl& d = dnnl_;
        require(d.n == run_.n && d.h == run_.h && d.w == run_.w, "Conv2d::backward",
                "the last forward did not run on oneDNN (set_engine before the forward)");
        dnnl::engine& eng = onednn::cpu_engine();
        dnnl::memory diff_dst(d.dst, eng, const_cast<float*>(grad_out.data()));
        if (d.bf16) {
            d.to_low_diff_dst.execute(d.stream, diff_dst, d.low_diff_dst);
            diff_dst = d.low_diff_dst;
        }
        if (weight_grad || (opt_.bias && !bias.frozen)) {
            float* const input_data = gathers() ? gathered_.data() : const_cast<float*>(input().data());
            const dnnl::memory src = d.bf16 ? d.low_src : dnnl::memory(d.src, eng, input_data);
            std::unordered_map<int, dnnl::memory> args{{DNNL_ARG_SRC, src}, {DNNL_ARG_DIFF_DST, diff_dst},
                                                       {DNNL_ARG_DIFF_WEIGHTS, d.diff_weights}};
            if (opt_.bias) args[DNNL_ARG_DIFF_BIAS] = d.diff_bias;
            d.backward_weights.execute(d.stream, args);
            if (weight_grad && d.diff_reorder) {
                resize(grad_gemm_, cout_, depth());  // [Cout x Cin*k*k]: the Parameter's layout
                dnnl::memory plain(d.user_weights, eng, grad_gemm_.data());
                d.to_plain_diff.execute(d.stream, d.diff_weights, plain);
            }
            d.stream.wait();
            if (weight_grad) {
                const float* g = d.diff_reorder ? grad_gemm_.data() : static_cast<const float*>(d.diff_weights.get_data_handle());
                // weight.grad is row-major [Cout x Cin*k*k] (its Matrix type), as oihw
                Eigen::Map<Eigen::ArrayXf>(weight.grad.data(), weight.grad.size()) +=
                    Eigen::Map<const Eigen::ArrayXf>(g, weight.grad.size());
            }
            if (opt_.bias && !bias.frozen)
                bias.grad.row(0) += Eigen::Map<const RowVector>(static_cast<const float*>(d.diff_bias.get_data_handle()), cout_);
        }
        if (!input_grad) {
            dx_.resize({0, 0, 0, 0});
            return dx_;
        }
        dx_.resize(input().shape());
        if (d.data_reorder) {
            dnnl::memory user(d.user_weights, eng, const_cast<float*>(weight.value.data()));
            d.to_data_weights.execute(d.stream, user, d.data_weights);
        }
        if (gathers()) gathered_grad_.resize(gathered_.shape());
        dnnl::memory diff_src(d.src, eng, gathers() ? gathered_grad_.data() : dx_.data());
        d.backward_data.execute(d.stream, {{DNNL_ARG_DIFF_DST, diff_dst}, {DNNL_ARG_WEIGHTS, d.data_weights},
                                           {DNNL_ARG_DIFF_SRC, diff_src}});
        d.stream.wait();
        if (gathers()) {
            dx_.fill(0.0f);
            scatter_add(gathered_grad_, dx_);
        }
        return dx_;
    }

    Dnnl dnnl_;
#endif

    const Tensor4& input() const { return input_.get(); }

    int cin_ = 0, cout_ = 0, k_ = 1;
    Options opt_;
    nn::Engine engine_ = nn::Engine::reference;
    nn::Precision precision_ = nn::Precision::fp32;
    bool training_ = false;
    Scratch run_;  // forward's, read by backward
    Matrix grad_gemm_;
    nn::KeptInput<Tensor4> input_;  // the training input, for backward
    Tensor4 dx_;
    Tensor4 gathered_, gathered_grad_;  // a strided or padded 1x1 layer's on oneDNN (gathers())
};
using Conv2d = BasicConv2d<>;

}  // namespace r4d::cnn

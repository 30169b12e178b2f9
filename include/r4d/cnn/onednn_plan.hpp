#pragma once
// onednn::Plan: a ResNet trunk (cnn/resnet_trunk.hpp) compiled by oneDNN for one input shape. Every
// convolution with its BatchNorm folded into weights converted ONCE to the layout its primitive
// chose (bf16 or fp32), ReLU and the residual add fused into the convolution as post-ops, and the
// activations left in the layout oneDNN chose for them (blocked or channels-last), so that no
// reorder runs between layers; the only conversions are the image in and the final map out (to
// r4d's fp32 NHWC). The residual's convolution writes into the shortcut's own buffer (oneDNN's sum
// post-op). Buffers of values that are dead are reused. Output sizes are conv2d's
// (window_output_size). Threads as in nn/onednn.hpp. Empty in a build without oneDNN.
#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "r4d/cnn/conv2d.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/onednn.hpp"
#include "r4d/nn/threads.hpp"

#ifdef R4D_HAVE_ONEDNN

namespace r4d::onednn {

// A convolution's weights with its BatchNorm folded in: w [Cout, Cin, k, k] (PyTorch's order),
// bias [Cout]; what Plan::conv converts to the primitive's layout.
struct FoldedConv {
    int cin = 0, cout = 0, kernel = 1, stride = 1, padding = 0, dilation = 1;
    std::vector<float> weight, bias;
};

template <class = void>  // lazy: compiled only in the units that use it
class BasicPlan {
public:
    using dt = dnnl::memory::data_type;
    using tag = dnnl::memory::format_tag;

    // The plan's input: an fp32 NHWC image {n, h, w, c}; values are built on it by conv/maxpool.
    // Made for the calling thread's count (nn::threads()); run it with the same count.
    BasicPlan(std::int64_t n, std::int64_t h, std::int64_t w, std::int64_t c, bool bf16)
        : act_(bf16 ? dt::bf16 : dt::f32), threads_(nn::threads()), stream_(cpu_engine()) {
        input_desc_ = dnnl::memory::desc({n, c, h, w}, dt::f32, tag::nhwc);
        input_ = dnnl::memory(input_desc_, cpu_engine(), DNNL_MEMORY_NONE);
        values_.push_back({input_desc_, -1, false});
    }

    static constexpr int input = 0;  // the value id of the image

    // y = relu?(conv(x) + bias [+ residual]); the residual value's buffer becomes y's (the
    // residual is consumed). Returns y's value id.
    int conv(int x, const FoldedConv& c, bool relu, int residual = -1) {
        nn::ThreadScope threads;  // oneDNN fixes a primitive's thread count when it is made
        const auto& xd = values_.at(std::size_t(x)).desc;
        const auto dims = xd.dims();  // n, c, h, w
        require(dims[1] == c.cin, "onednn::Plan::conv", "input has ", dims[1], " channels, the convolution expects ",
                c.cin);
        const std::int64_t oh = cnn::window_output_size(dims[2], c.kernel, c.stride, c.padding, c.dilation);
        const std::int64_t ow = cnn::window_output_size(dims[3], c.kernel, c.stride, c.padding, c.dilation);
        require(oh > 0 && ow > 0, "onednn::Plan::conv", "a ", dims[2], " x ", dims[3], " map is smaller than the ",
                c.kernel, "x", c.kernel, " window");
        const dnnl::memory::desc src_any({dims[0], c.cin, dims[2], dims[3]}, act_, tag::any);
        const dnnl::memory::desc w_any({c.cout, c.cin, c.kernel, c.kernel}, act_, tag::any);
        const dnnl::memory::desc bias_md({c.cout}, dt::f32, tag::a);
        const dnnl::memory::desc dst_md = residual >= 0 ? values_.at(std::size_t(residual)).desc
                                                        : dnnl::memory::desc({dims[0], c.cout, oh, ow}, act_, tag::any);
        const dnnl::convolution_forward::desc d(dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_direct,
                                                src_any, w_any, bias_md, dst_md, {c.stride, c.stride},
                                                {c.dilation - 1, c.dilation - 1}, {c.padding, c.padding},
                                                {c.padding, c.padding});
        dnnl::post_ops ops;
        if (residual >= 0) ops.append_sum(1.0f);
        if (relu) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_relu, 0.0f, 0.0f);
        dnnl::primitive_attr attr;
        attr.set_post_ops(ops);
        const dnnl::convolution_forward::primitive_desc pd(d, attr, cpu_engine());
        impls_.emplace_back(pd.impl_info_str());

        // Weights and bias, converted once.
        const dnnl::memory::desc w_user({c.cout, c.cin, c.kernel, c.kernel}, dt::f32, tag::oihw);
        dnnl::memory w_src(w_user, cpu_engine(), const_cast<float*>(c.weight.data()));
        dnnl::memory w(pd.weights_desc(), cpu_engine());
        dnnl::memory b(bias_md, cpu_engine());
        std::copy(c.bias.begin(), c.bias.end(), static_cast<float*>(b.get_data_handle()));
        dnnl::reorder(w_src, w).execute(stream_, w_src, w);
        stream_.wait();

        const int src = as(x, pd.src_desc());
        const int y = residual >= 0 ? residual : add_value(pd.dst_desc());
        add_step(dnnl::convolution_forward(pd), {{DNNL_ARG_SRC, src}, {DNNL_ARG_DST, y}},
                 {{DNNL_ARG_WEIGHTS, w}, {DNNL_ARG_BIAS, b}});
        return y;
    }

    // PyTorch's MaxPool2d(kernel, stride, padding) (padding counts as -inf, ceil_mode false).
    int maxpool(int x, int kernel, int stride, int padding) {
        nn::ThreadScope threads;
        const auto& xd = values_.at(std::size_t(x)).desc;
        const auto dims = xd.dims();
        const std::int64_t oh = cnn::window_output_size(dims[2], kernel, stride, padding, 1);
        const std::int64_t ow = cnn::window_output_size(dims[3], kernel, stride, padding, 1);
        require(oh > 0 && ow > 0, "onednn::Plan::maxpool", "a ", dims[2], " x ", dims[3], " map is smaller than the ",
                kernel, "x", kernel, " window");
        const dnnl::memory::desc dst_any({dims[0], dims[1], oh, ow}, xd.data_type(), tag::any);
        const dnnl::pooling_forward::desc d(dnnl::prop_kind::forward_inference, dnnl::algorithm::pooling_max, xd,
                                            dst_any, {stride, stride}, {kernel, kernel}, {padding, padding},
                                            {padding, padding});
        const dnnl::pooling_forward::primitive_desc pd(d, cpu_engine());
        impls_.emplace_back(pd.impl_info_str());
        const int y = add_value(pd.dst_desc());
        add_step(dnnl::pooling_forward(pd), {{DNNL_ARG_SRC, x}, {DNNL_ARG_DST, y}});
        return y;
    }

    // Marks a value dead: its buffer serves later values.
    void release(int x) {
        auto& v = values_.at(std::size_t(x));
        if (v.buffer >= 0 && !v.released) free_.push_back(v.buffer);
        v.released = true;
    }

    // Ends the plan at value y, converted to fp32 NHWC.
    void finish(int y) {
        nn::ThreadScope threads;
        const auto dims = values_.at(std::size_t(y)).desc.dims();
        output_desc_ = dnnl::memory::desc(dims, dt::f32, tag::nhwc);
        out_dims_ = {std::size_t(dims[0]), std::size_t(dims[2]), std::size_t(dims[3]), std::size_t(dims[1])};
        output_ = dnnl::memory(output_desc_, cpu_engine(), DNNL_MEMORY_NONE);
        values_.push_back({output_desc_, -1, false});
        const int out = int(values_.size()) - 1;
        add_step(reorder(values_[std::size_t(y)].desc, output_desc_), {{DNNL_ARG_FROM, y}, {DNNL_ARG_TO, out}});
        memories_.resize(values_.size());
        for (std::size_t i = 0; i < values_.size(); ++i) {
            const auto& v = values_[i];
            if (v.buffer >= 0) memories_[i] = dnnl::memory(v.desc, cpu_engine(), buffers_[std::size_t(v.buffer)].get());
        }
        memories_[std::size_t(input)] = input_;
        memories_[std::size_t(out)] = output_;
        output_id_ = out;
        for (auto& st : steps_) {  // the arguments, once (run only re-points the image and the map)
            st.args.insert(st.constants.begin(), st.constants.end());
            for (const auto& [arg, id] : st.values) st.args.emplace(arg, memories_[std::size_t(id)]);
        }
    }

    // Runs the plan on an fp32 NHWC image of the plan's shape; writes the final map to out.
    const Tensor4& run(const Tensor4& image, Tensor4& out) {
        require(output_id_ >= 0, "onednn::Plan::run", "the plan is not finished");
        out.resize(out_dims_);
        memories_[std::size_t(input)].set_data_handle(const_cast<float*>(image.data()));
        memories_[std::size_t(output_id_)].set_data_handle(out.data());
        nn::ThreadScope threads;
        for (auto& st : steps_) st.primitive.execute(stream_, st.args);
        stream_.wait();
        return out;
    }

    bool bf16() const { return act_ == dt::bf16; }
    int threads() const { return threads_; }
    int reorders() const { return reorders_; }  // layout conversions between layers (0 is the aim)
    // Implementation names oneDNN chose, one per primitive (e.g. "brg:avx512_core_amx").
    const std::vector<std::string>& implementations() const { return impls_; }

private:
    struct Value {
        dnnl::memory::desc desc;
        int buffer = -1;  // index into buffers_; -1 for the caller's input and output
        bool released = false;
    };
    struct Step {
        dnnl::primitive primitive;
        std::vector<std::pair<int, int>> values;  // (argument, value id)
        std::vector<std::pair<int, dnnl::memory>> constants;
        std::unordered_map<int, dnnl::memory> args;  // both, made by finish
    };
    struct FreeBytes {
        void operator()(void* p) const { std::free(p); }
    };

    void add_step(dnnl::primitive p, std::vector<std::pair<int, int>> values,
                  std::vector<std::pair<int, dnnl::memory>> constants = {}) {
        steps_.push_back(Step{std::move(p), std::move(values), std::move(constants), {}});
    }
    static dnnl::reorder reorder(const dnnl::memory::desc& from, const dnnl::memory::desc& to) {
        return dnnl::reorder(dnnl::reorder::primitive_desc(cpu_engine(), from, cpu_engine(), to));
    }

    int add_value(const dnnl::memory::desc& d) {
        const std::size_t bytes = d.get_size();
        int buffer = -1;
        for (std::size_t i = 0; i < free_.size(); ++i)
            if (buffer_bytes_[std::size_t(free_[i])] >= bytes) {
                buffer = free_[i];
                free_.erase(free_.begin() + std::ptrdiff_t(i));
                break;
            }
        if (buffer < 0) {
            const std::size_t rounded = (bytes + 63) / 64 * 64;
            buffers_.emplace_back(std::aligned_alloc(64, rounded));
            require(buffers_.back() != nullptr, "onednn::Plan", "cannot allocate ", rounded, " bytes");
            buffer_bytes_.push_back(rounded);
            buffer = int(buffers_.size()) - 1;
        }
        values_.push_back({d, buffer, false});
        return int(values_.size()) - 1;
    }

    // Value x in layout d: x itself, or a reordered copy (counted).
    int as(int x, const dnnl::memory::desc& d) {
        if (values_.at(std::size_t(x)).desc == d) return x;
        if (x != input) ++reorders_;
        const int y = add_value(d);
        add_step(reorder(values_[std::size_t(x)].desc, d), {{DNNL_ARG_FROM, x}, {DNNL_ARG_TO, y}});
        return y;
    }

    dt act_;
    int threads_;
    dnnl::stream stream_;
    dnnl::memory::desc input_desc_, output_desc_;
    dnnl::memory input_, output_;
    std::vector<Value> values_;
    std::vector<std::unique_ptr<void, FreeBytes>> buffers_;
    std::vector<std::size_t> buffer_bytes_;
    std::vector<int> free_;
    std::vector<dnnl::memory> memories_;
    std::vector<Step> steps_;
    std::vector<std::string> impls_;
    std::array<std::size_t, 4> out_dims_{};
    int output_id_ = -1, reorders_ = 0;
};
using Plan = BasicPlan<>;

}  // namespace r4d::onednn

#endif  // R4D_HAVE_ONEDNN

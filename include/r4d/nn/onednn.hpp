#pragma once
// oneDNN for r4d: present when r4d is built with Debian's oneDNN (`libdnnl-dev`; CMake option
// R4D_ONEDNN, which defines R4D_HAVE_ONEDNN). Without it this header declares only `available()`
// (false) and `bf16_supported()`. With it: the CPU engine and the bf16 matmul of the ROI FCs
// (nn::Linear); the CNN trunk's compiled plan is cnn/onednn_plan.hpp.
//
// Threads: oneDNN's CPU runtime here is OpenMP, the same pool as r4d's (nn/threads.hpp). Each run
// holds an nn::ThreadScope, which sets the calling thread's OpenMP count to nn::threads() for its
// duration, so a build without -fopenmp runs oneDNN on one thread as it runs everything else, and
// R4D_THREADS governs both in a build with it.
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/threads.hpp"

#ifdef R4D_HAVE_ONEDNN
#include <oneapi/dnnl/dnnl.hpp>
#endif

namespace r4d::onednn {

// Whether this build has oneDNN.
constexpr bool available() {
#ifdef R4D_HAVE_ONEDNN
    return true;
#else
    return false;
#endif
}

// Whether the CPU has native bf16 products (AVX512_BF16; AMX machines have it too). oneDNN would
// emulate bf16 elsewhere, slower than fp32, so r4d then stays in fp32.
inline bool bf16_supported() {
#if defined(__x86_64__) || defined(__i386__)
    static const bool cpu = __builtin_cpu_supports("avx512bf16");
    return available() && cpu;
#else
    return false;
#endif
}

#ifdef R4D_HAVE_ONEDNN

inline dnnl::engine& cpu_engine() {
    static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
    return engine;
}

// y [m x n] = x [m x k] w^T for w [n x k] (nn::Linear's layout) in bf16 with fp32 sums: w is
// converted once, to the blocked layout oneDNN's matmul chose, x on every call.
template <class = void>  // lazy: compiled only in the units that use it
class BasicBf16Matmul {
public:
    explicit BasicBf16Matmul(const Matrix& w) : n_(w.rows()), k_(w.cols()) {
        nn::ThreadScope threads;
        const auto pd = primitive_desc(kLayoutRows, dnnl::memory::desc({k_, n_}, dt::bf16, tag::any));
        weights_ = dnnl::memory(pd.weights_desc(), cpu_engine());
        dnnl::memory user(dnnl::memory::desc({k_, n_}, dt::f32, tag::ba), cpu_engine(), const_cast<float*>(w.data()));
        dnnl::stream stream(cpu_engine());
        dnnl::reorder(user, weights_).execute(stream, user, weights_);
        stream.wait();
    }

    // One call's primitive and buffers, for one row count.
    struct Scratch {
        std::int64_t m = -1;
        int threads = 0;
        dnnl::matmul matmul;
        dnnl::reorder to_bf16;
        dnnl::memory x, xb, y, weights;
        dnnl::stream stream;
        std::unordered_map<int, dnnl::memory> args;
    };

    // y is resized to [x.rows() x n].
    void multiply(const Matrix& x, Matrix& y, Scratch& s) const {
        require(x.cols() == k_, "onednn::Bf16Matmul", "input ", shape_of(x), " for weights of ", k_, " columns");
        const std::int64_t m = x.rows();
        resize(y, m, n_);
        nn::ThreadScope threads;
        // (the scratch keeps the weights it was made for alive: a new matmul never looks the same)
        if (s.m != m || s.threads != nn::threads() || s.weights.get(true) != weights_.get()) {
            s.threads = nn::threads();
            s.stream = dnnl::stream(cpu_engine());
            s.matmul = dnnl::matmul(primitive_desc(m, weights_.get_desc()));
            const dnnl::memory::desc xf({m, k_}, dt::f32, tag::ab), xb({m, k_}, dt::bf16, tag::ab);
            s.x = dnnl::memory(xf, cpu_engine(), DNNL_MEMORY_NONE);
            s.xb = dnnl::memory(xb, cpu_engine());
            s.y = dnnl::memory(dnnl::memory::desc({m, n_}, dt::f32, tag::ab), cpu_engine(), DNNL_MEMORY_NONE);
            s.to_bf16 = dnnl::reorder(dnnl::reorder::primitive_desc(cpu_engine(), xf, cpu_engine(), xb));
            s.weights = weights_;
            s.args = {{DNNL_ARG_SRC, s.xb}, {DNNL_ARG_WEIGHTS, weights_}, {DNNL_ARG_DST, s.y}};
            s.m = m;
        }
        s.x.set_data_handle(const_cast<float*>(x.data()));
        s.y.set_data_handle(y.data());
        s.to_bf16.execute(s.stream, s.x, s.xb);
        s.matmul.execute(s.stream, s.args);
        s.stream.wait();
    }

private:
    using dt = dnnl::memory::data_type;
    using tag = dnnl::memory::format_tag;
    static constexpr std::int64_t kLayoutRows = 256;  // the row count whose primitive picks w's layout

    dnnl::matmul::primitive_desc primitive_desc(std::int64_t m, const dnnl::memory::desc& w) const {
        const dnnl::matmul::desc d(dnnl::memory::desc({m, k_}, dt::bf16, tag::ab), w,
                                   dnnl::memory::desc({m, n_}, dt::f32, tag::ab));
        return dnnl::matmul::primitive_desc(d, cpu_engine());
    }

    std::int64_t n_, k_;
    dnnl::memory weights_;
};
using Bf16Matmul = BasicBf16Matmul<>;

#endif  // R4D_HAVE_ONEDNN

}  // namespace r4d::onednn

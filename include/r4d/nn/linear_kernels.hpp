#pragma once
// The products behind nn::Linear's forward: y = x w^T with w row-major [out x in] (PyTorch's
// layout), in fp32 and, on CPUs with AVX512_BF16, bf16.
//
// Products with few rows (up to stream_rows: a frame's ROIs, single crops) are bound by reading
// w, not by arithmetic, and Eigen's GEMM would first copy (pack) all of w: small_rows_product
// reads w once in its own row-major order, with SIMD dot products over `in` for tiles of rows x
// outputs and prefetching. bf16_product is the same loop on bf16 weights (vdpbf16ps). Both split
// their outputs over the calling thread's OpenMP threads (nn/threads.hpp). Timings: bench_head
// RoiFc/rows:N.
#include <algorithm>
#include <cstdint>

#include "r4d/core/tensor.hpp"
#include "r4d/nn/threads.hpp"

#if defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__))
#include <immintrin.h>
#endif

namespace r4d::nn {

namespace detail {

// One SIMD register of floats and the four operations the products below need; plain floats
// (lanes = 1) without AVX, so the same kernels are the portable fallback.
struct Simd {
#if defined(__AVX512F__)
    using V = __m512;
    static constexpr int lanes = 16;
    static V zero() { return _mm512_setzero_ps(); }
    static V load(const float* p) { return _mm512_loadu_ps(p); }
    static V fma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
    static float sum(V v) { return _mm512_reduce_add_ps(v); }
#elif defined(__AVX2__) && defined(__FMA__)
    using V = __m256;
    static constexpr int lanes = 8;
    static V zero() { return _mm256_setzero_ps(); }
    static V load(const float* p) { return _mm256_loadu_ps(p); }
    static V fma(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
    static float sum(V v) {
        const __m128 h = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
        const __m128 q = _mm_add_ps(h, _mm_movehl_ps(h, h));
        return _mm_cvtss_f32(_mm_add_ss(q, _mm_movehdup_ps(q)));
    }
#else
    using V = float;
    static constexpr int lanes = 1;
    static V zero() { return 0.0f; }
    static V load(const float* p) { return *p; }
    static V fma(V a, V b, V c) { return a * b + c; }
    static float sum(V v) { return v; }
#endif
};

// How far ahead each tile prefetches its weight rows: 6-8 rows x 1 KB in flight covers DRAM
// latency x bandwidth (~100 ns x 35 GB/s = 3.5 KB) and stays well inside L1.
inline constexpr Eigen::Index prefetch_bytes = 1024;

// y[i, o] += sum_{k < len} x[i, k] w[o, k] for R rows i of x and O rows o of w: R x O vector
// accumulators (each loaded vector of w serves R rows, each of x O rows), reduced once at the end.
template <int R, int O>
inline void dot_tile(const float* x, Eigen::Index ldx, const float* w, Eigen::Index ldw, Eigen::Index len, float* y,
                     Eigen::Index ldy) {
    using V = Simd::V;
    constexpr int lanes = Simd::lanes;
    V acc[R][O];
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) acc[r][o] = Simd::zero();
    Eigen::Index k = 0;
    for (; k + lanes <= len; k += lanes) {
#if defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__))
        for (int o = 0; o < O; ++o)
            _mm_prefetch(reinterpret_cast<const char*>(w + o * ldw + k) + prefetch_bytes, _MM_HINT_T0);
#endif
        V xv[R];
        for (int r = 0; r < R; ++r) xv[r] = Simd::load(x + r * ldx + k);
        for (int o = 0; o < O; ++o) {
            const V wv = Simd::load(w + o * ldw + k);
            for (int r = 0; r < R; ++r) acc[r][o] = Simd::fma(xv[r], wv, acc[r][o]);
        }
    }
    float sum[R][O];
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) sum[r][o] = Simd::sum(acc[r][o]);
    for (; k < len; ++k)  // fewer than `lanes` columns left
        for (int r = 0; r < R; ++r)
            for (int o = 0; o < O; ++o) sum[r][o] += x[r * ldx + k] * w[o * ldw + k];
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) y[r * ldy + o] += sum[r][o];
}

#if defined(__AVX512BF16__)
// The same on bf16 rows (padded to 32 values): 32 products per register and instruction
// (vdpbf16ps), sums in fp32.
template <int R, int O>
inline void dot_tile(const std::uint16_t* x, Eigen::Index ldx, const std::uint16_t* w, Eigen::Index ldw,
                     Eigen::Index len, float* y, Eigen::Index ldy) {
    __m512 acc[R][O];
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) acc[r][o] = _mm512_setzero_ps();
    for (Eigen::Index k = 0; k < len; k += 32) {
        for (int o = 0; o < O; ++o) _mm_prefetch(reinterpret_cast<const char*>(w + o * ldw + k) + prefetch_bytes, _MM_HINT_T0);
        __m512bh xv[R];
        for (int r = 0; r < R; ++r) xv[r] = __m512bh(_mm512_loadu_si512(x + r * ldx + k));
        for (int o = 0; o < O; ++o) {
            const __m512bh wv = __m512bh(_mm512_loadu_si512(w + o * ldw + k));
            for (int r = 0; r < R; ++r) acc[r][o] = _mm512_dpbf16_ps(acc[r][o], xv[r], wv);
        }
    }
    for (int r = 0; r < R; ++r)
        for (int o = 0; o < O; ++o) y[r * ldy + o] += _mm512_reduce_add_ps(acc[r][o]);
}
#endif

// All n rows of x against O rows of w (float or bf16): tiles of R rows, the last n % R rows in
// one smaller tile.
template <int R, int O, class T>
inline void dot_rows(const T* x, Eigen::Index ldx, Eigen::Index n, const T* w, Eigen::Index ldw, Eigen::Index len,
                     float* y, Eigen::Index ldy) {
    Eigen::Index i = 0;
    for (; i + R <= n; i += R) dot_tile<R, O>(x + i * ldx, ldx, w, ldw, len, y + i * ldy, ldy);
    if constexpr (R > 1)
        if (i < n) dot_rows<R - 1, O>(x + i * ldx, ldx, n - i, w, ldw, len, y + i * ldy, ldy);
}

// Outputs [o0, o1) of y += x w^T for n rows of x, x and w rows of `in` values (their leading
// dimension), in column blocks of `block`: tiles of 8 outputs x 3 rows for few rows (memory-bound:
// eight weight rows in flight), else 6 x 4 (compute-bound: 24 accumulators); single outputs last.
template <class T>
inline void dot_outputs(const T* x, const T* w, Eigen::Index n, Eigen::Index in, Eigen::Index o0, Eigen::Index o1,
                        Eigen::Index block, float* y, Eigen::Index ldy) {
    const auto outputs = [&]<int R, int O>(Eigen::Index k0, Eigen::Index len) {
        Eigen::Index o = o0;
        for (; o + O <= o1; o += O) dot_rows<R, O>(x + k0, in, n, w + o * in + k0, in, len, y + o, ldy);
        for (; o < o1; ++o) dot_rows<R, 1>(x + k0, in, n, w + o * in + k0, in, len, y + o, ldy);
    };
    for (Eigen::Index k0 = 0; k0 < in; k0 += block) {
        const Eigen::Index len = std::min(in, k0 + block) - k0;
        if (n <= 3)
            outputs.template operator()<3, 8>(k0, len);
        else
            outputs.template operator()<4, 6>(k0, len);
    }
}

// Products with up to this many rows take small_rows_product (see the top of the file). Measured
// here (bench_head RoiFc), one thread, in=50176, out=1024: 101 rows 130 vs Eigen's 120 GFLOP/s, 128 rows equal.
inline constexpr Eigen::Index stream_rows = 112;

// Products below parallel_macs multiply-adds (~0.15 ms on one core) stay on one thread: the
// fork and join of a parallel region cost more than they save there (measured: the attention's
// small layers ran 2x slower on 2 threads than on 1).
inline constexpr double parallel_macs = 1 << 24;

// Runs f (an Eigen product of `macs` multiply-adds) on one thread below parallel_macs (the
// calling thread's count only: see nn/threads.hpp).
template <class F>
inline void eigen_product(double macs, F&& f) {
    if (threads() > 1 && macs < parallel_macs) {
        ThreadScope one(1);
        f();
        return;
    }
    f();
}

// Calls f(o0, o1) on ranges covering [0, out). Where OpenMP is on and the caller has several threads
// (and this is not already inside a parallel region), the threads take contiguous ranges of
// outputs, whole multiples of 24 (tiles of 8 and 6): each streams its own part of w.
template <class F>
inline void split_outputs(Eigen::Index out, double macs, F&& f) {
#ifdef _OPENMP
    const int n = threads();
    constexpr Eigen::Index align = 24;
    if (n > 1 && macs >= parallel_macs && omp_get_num_threads() == 1 && out >= align * n) {
        const auto split = [&](int t) { return t == n ? out : out * t / n / align * align; };
#pragma omp parallel for num_threads(n) schedule(static)
        for (int t = 0; t < n; ++t) f(split(t), split(t + 1));
        return;
    }
#endif
    f(Eigen::Index(0), out);
}

// y = x w^T (y resized to [n x out], overwritten), w row-major [out x in], x row-major [n x in],
// meant for n <= stream_rows. Reads w once, in its own order (x is re-read from L2).
template <class = void>  // lazy: compiled only in the units that use it
inline void small_rows_product(const Matrix& x, const Matrix& w, Matrix& y) {
    set_zero(y, x.rows(), w.rows());
    if (x.rows() == 0) return;
    const Eigen::Index n = x.rows(), in = x.cols();
    // Column blocks keep n x block floats of x (256 KB) in L2 while the weights stream past; the
    // fewer the rows, the longer the blocks (a single row takes all columns: one reduction per
    // output).
    const Eigen::Index block = std::min(in, std::max<Eigen::Index>(1024, 65536 / n / 16 * 16));
    split_outputs(w.rows(), double(n) * double(in) * double(w.rows()), [&](Eigen::Index o0, Eigen::Index o1) {
        dot_outputs(x.data(), w.data(), n, in, o0, o1, block, y.data(), y.cols());
    });
}

// bfloat16 weights: the top 16 bits of a float, rows zero-padded to a multiple of 32 values (one
// AVX512_BF16 dot-product step), so the kernels need no tails.
using Bf16Matrix = Eigen::Matrix<std::uint16_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Whether this build and this CPU run the bf16 product (otherwise Linear stays in fp32).
inline bool bf16_available() {
#if defined(__AVX512BF16__)
    static const bool cpu = __builtin_cpu_supports("avx512bf16");
    return cpu;
#else
    return false;
#endif
}

#if defined(__AVX512BF16__)
// a rounded to bf16 (nearest even), [rows x cols padded to 32]; out is resized.
template <class = void>  // lazy: compiled only in the units that use it
inline void to_bf16(const Matrix& a, Bf16Matrix& out) {
    const Eigen::Index cols = a.cols(), padded = (cols + 31) / 32 * 32;
    set_zero(out, a.rows(), padded);
    for (Eigen::Index i = 0; i < a.rows(); ++i) {
        const float* src = a.data() + i * cols;
        auto* dst = reinterpret_cast<__m512bh*>(out.data() + i * padded);
        for (Eigen::Index k = 0; k < padded; k += 32) {
            const auto part = [&](Eigen::Index k0) {
                const Eigen::Index m = std::clamp<Eigen::Index>(cols - k0, 0, 16);
                return _mm512_maskz_loadu_ps(__mmask16((1u << m) - 1u), src + k0);
            };
            _mm512_storeu_si512(dst + k / 32, __m512i(_mm512_cvtne2ps_pbh(part(k + 16), part(k))));
        }
    }
}

// y = x w^T with w in bf16 (as to_bf16 makes it) and x rounded to bf16 on the way in; any n, in
// chunks of up to stream_rows rows (each chunk streams w once: the cost of a pass over w is small
// next to the chunk's products). The loops of small_rows_product (dot_outputs), x blocks of
// 256 KB of bf16.
// xb: the caller's buffer for x in bf16 (kept across calls).
template <class = void>  // lazy: compiled only in the units that use it
inline void bf16_product(const Matrix& x, const Bf16Matrix& w, Matrix& y, Bf16Matrix& xb) {
    const Eigen::Index n = x.rows(), out = w.rows(), in = w.cols();
    set_zero(y, n, out);
    to_bf16(x, xb);
    for (Eigen::Index i0 = 0; i0 < n; i0 += stream_rows) {
        const Eigen::Index rows = std::min(stream_rows, n - i0);
        const std::uint16_t* xi = xb.data() + i0 * in;
        float* yi = y.data() + i0 * out;
        const Eigen::Index block = std::min(in, std::max<Eigen::Index>(1024, 131072 / rows / 32 * 32));
        split_outputs(out, double(rows) * double(in) * double(out), [&](Eigen::Index o0, Eigen::Index o1) {
            dot_outputs(xi, w.data(), rows, in, o0, o1, block, yi, out);
        });
    }
}
#endif

}  // namespace detail

}  // namespace r4d::nn

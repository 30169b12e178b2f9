#pragma once
// Eigen, as every r4d header includes it (instead of <Eigen/Core> directly).
//
// GCC 12's <avx512fintrin.h> makes _mm512_undefined_ps() and its kin from an uninitialised
// self-copy (`__m512 __Y = __Y;`, GCC bug 105593; seen with Debian 12's GCC 12.2), so every AVX-512 GEMM
// of Eigen's that a translation unit instantiates at -O2 or above warns -Wmaybe-uninitialized or
// -Wuninitialized from inside the intrinsics: hundreds of lines per build. GCC keeps diagnostic
// pragmas by source location, so ignoring the two warnings around the first inclusion of
// <immintrin.h> silences those lines of the compiler's header and nothing else (r4d's own code and
// Eigen's keep both warnings). Included before xtensor, whose xsimd includes <immintrin.h> too.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12 && (defined(__x86_64__) || defined(__i386__))
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#endif
#include <Eigen/Core>

namespace r4d {

// Resizes a dynamic Eigen matrix or vector, and never leaves it dangling. Eigen 3.4's resize
// frees the old buffer before it allocates the new one, so an allocation that fails
// (std::bad_alloc) leaves the matrix holding the freed pointer, which its destructor frees again:
// a double free while the exception unwinds (issue 30). Emptying the matrix first (a move, so the
// old buffer is freed by the temporary) makes a failure leave an empty matrix. Every scratch
// buffer that outlives a call (layers' caches, workspaces) is sized through these.
template <class M>
void resize(M& m, Eigen::Index rows, Eigen::Index cols) {
    if (m.rows() == rows && m.cols() == cols) return;
    if (m.size() != rows * cols) m = M();
    m.resize(rows, cols);
}
template <class M>
void resize(M& m, Eigen::Index size) {
    if (m.size() == size) return;
    m = M();
    m.resize(size);
}
// m = a rows x cols matrix of zeros, sized through resize().
template <class M>
void set_zero(M& m, Eigen::Index rows, Eigen::Index cols) {
    resize(m, rows, cols);
    m.setZero();
}
// dst = e with dst sized through resize() first (Eigen's assignment would resize it in place).
template <class M, class Expr>
M& assign(M& dst, const Expr& e) {
    resize(dst, e.rows(), e.cols());
    dst = e;
    return dst;
}

}  // namespace r4d

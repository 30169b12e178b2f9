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

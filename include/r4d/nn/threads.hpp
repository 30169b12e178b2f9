#pragma once
// Threading of r4d's products, decided in this one place.
//
// r4d runs on ONE thread pool: OpenMP's, which exists only when the program is compiled with
// -fopenmp (Eigen then parallelises each GEMM with it, and nn::Linear's streaming kernel splits
// its outputs). Without -fopenmp everything is single-threaded and threads() is 1. The count is
// the CALLING thread's (OpenMP's per-thread nthreads-var, which Eigen reads as long as nobody
// calls Eigen::setNbThreads): two threads that each run an estimator choose their counts
// independently, and nothing here changes a process-wide setting. Never combine this with a
// second pool (a threaded BLAS behind Eigen, or an outer OpenMP loop over layers): stacked pools
// made small operations 4-20x slower and erratic on this machine. Tests run single-threaded.
#include "r4d/core/eigen.hpp"

#ifdef _OPENMP
#include <omp.h>
#elif defined(R4D_HAVE_ONEDNN)
// libgomp's, which oneDNN's OpenMP runtime links: present, and used by oneDNN, even in a build
// without -fopenmp (ThreadScope below).
extern "C" int omp_get_max_threads();
extern "C" void omp_set_num_threads(int);
#endif

namespace r4d::nn {

// The calling thread's thread count for parallel products.
inline int threads() {
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}

// Sets the calling thread's count (n >= 1; a no-op without OpenMP); returns the count now in effect.
inline int set_threads(int n) {
#ifdef _OPENMP
    omp_set_num_threads(n < 1 ? 1 : n);
#else
    (void)n;
#endif
    return threads();
}

// Calls f(b) for every b in [0, count): on the calling thread's threads where OpenMP is on and
// this is not already inside a parallel region, else in order on this thread. For memory-bound
// passes over independent blocks; a caller that reduces keeps one partial result per block and
// adds them in block order, so its bits do not depend on the thread count.
template <class F>
inline void parallel_blocks(long count, F&& f) {
#ifdef _OPENMP
    const int n = threads();
    if (n > 1 && count > 1 && omp_get_num_threads() == 1) {
#pragma omp parallel for num_threads(n) schedule(static)
        for (long b = 0; b < count; ++b) f(b);
        return;
    }
#endif
    for (long b = 0; b < count; ++b) f(b);
}

// The calling thread's count in the OpenMP runtime set for a scope, and restored after. The runtime
// is r4d's own pool with -fopenmp, and oneDNN's (the same libgomp) in a build with oneDNN but
// without -fopenmp; with neither there is none and this does nothing.
//   ThreadScope()    the runtime's count set to threads(): oneDNN runs on as many threads as r4d,
//                    so on one in a build without -fopenmp (oneDNN fixes a primitive's count
//                    when it is made: hold one while making primitives too);
//   ThreadScope(n)   the count set to n (>= 1).
class ThreadScope {
public:
    ThreadScope() : ThreadScope(threads()) {}
    explicit ThreadScope(int n) : before_(runtime_threads()) { set_runtime_threads(n < 1 ? 1 : n); }
    ~ThreadScope() { set_runtime_threads(before_); }
    ThreadScope(const ThreadScope&) = delete;
    ThreadScope& operator=(const ThreadScope&) = delete;

private:
    static int runtime_threads() {
#if defined(_OPENMP) || defined(R4D_HAVE_ONEDNN)
        return omp_get_max_threads();
#else
        return 1;
#endif
    }
    static void set_runtime_threads(int n) {
#if defined(_OPENMP) || defined(R4D_HAVE_ONEDNN)
        omp_set_num_threads(n);
#else
        (void)n;
#endif
    }

    int before_;
};

}  // namespace r4d::nn

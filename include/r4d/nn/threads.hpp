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

// The calling thread's count set to n for a scope, and restored after.
class ThreadScope {
public:
    explicit ThreadScope(int n) : before_(threads()) { set_threads(n); }
    ~ThreadScope() { set_threads(before_); }
    ThreadScope(const ThreadScope&) = delete;
    ThreadScope& operator=(const ThreadScope&) = delete;

private:
    int before_;
};

}  // namespace r4d::nn

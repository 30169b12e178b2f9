#pragma once
// Threading of the CNN backend, decided in this one place.
//
// r4d runs on ONE thread pool: Eigen's own, which exists only when the program is compiled with
// -fopenmp (Eigen then parallelises each GEMM with OpenMP). Without -fopenmp everything is
// single-threaded and set_num_threads() is a no-op that reports 1. im2col, pooling and BatchNorm
// stay serial: they are memory-bound and small next to the GEMMs. Never combine this with a
// second pool (a threaded BLAS behind Eigen, or an outer OpenMP loop over layers): stacked pools
// made small operations 4-20x slower and erratic on this machine. Tests run single-threaded.
#include <Eigen/Core>

namespace r4d::cnn {

// Sets the number of threads of Eigen's GEMMs (n >= 1); returns the number now in effect.
inline int set_num_threads(int n) {
    Eigen::setNbThreads(n < 1 ? 1 : n);
    return Eigen::nbThreads();
}

inline int num_threads() { return Eigen::nbThreads(); }

}  // namespace r4d::cnn

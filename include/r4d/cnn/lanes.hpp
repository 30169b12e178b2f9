#pragma once
// A few channels of a channels-last map at once, in GNU vector types (GCC and Clang), for the
// trunk's memory-bound passes over narrow maps (8 to 64 channels a pixel): on Eigen's
// dynamic-size rows or on plain arrays GCC left them scalar, with a branch per value.
//
// for_lanes(channels, f) calls f(c0, Floats{}, Doubles{}) for each group of `width` channels and
// then f(c, float{}, double{}) for each channel beyond the last full group, so one generic lambda
// serves both: load, store, widen and the arithmetic operators work on either. Each lane does
// what the scalar code does for its channel, in the same order: the results are the same bits as
// a loop over channels, at any width. The width follows the instruction set the unit is compiled
// for (as Eigen's packets do), so no vector crosses a call in an ABI that lacks its registers.
#include <cstdint>
#include <cstring>

namespace r4d::cnn::lanes {

#if defined(__AVX512F__)
inline constexpr int width = 8;  // Doubles fill a 512-bit register
#elif defined(__AVX__)
inline constexpr int width = 4;
#else
inline constexpr int width = 2;  // 128-bit registers (x86-64's SSE2, Arm's NEON)
#endif
using Floats = float __attribute__((vector_size(4 * width)));
using Doubles = double __attribute__((vector_size(8 * width)));
using Mask = std::int32_t __attribute__((vector_size(4 * width)));  // what comparing Floats gives
using Indices = std::uint32_t __attribute__((vector_size(4 * width)));

template <class F>
inline void for_lanes(int channels, F&& f) {
    int c = 0;
    for (; c + width <= channels; c += width) f(c, Floats{}, Doubles{});
    for (; c < channels; ++c) f(c, 0.0f, 0.0);
}

// V from the memory at p (unaligned), and back.
template <class V, class T>
inline V load(const T* p) {
    V v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
template <class V, class T>
inline void store(T* p, const V& v) {
    std::memcpy(p, &v, sizeof v);
}

// Each lane's channel offset within its group: 0, 1, ..., width - 1 (0 for one channel).
inline std::uint32_t iota(float) { return 0; }
inline Indices iota(Floats) {
    Indices v;
    for (int k = 0; k < width; ++k) v[k] = std::uint32_t(k);
    return v;
}

inline double widen(float v) { return v; }
inline Doubles widen(Floats v) { return __builtin_convertvector(v, Doubles); }

// max(v, 0) as std::max and Eigen's cwiseMax (a NaN or a -0 stays), and g where y > 0, else 0:
// the ReLU and its backward.
inline float relu(float v) { return v < 0.0f ? 0.0f : v; }
inline Floats relu(Floats v) { return v < 0.0f ? Floats{} : v; }
inline float where_positive(float y, float g) { return y > 0.0f ? g : 0.0f; }
inline Floats where_positive(Floats y, Floats g) { return y > 0.0f ? g : Floats{}; }

}  // namespace r4d::cnn::lanes

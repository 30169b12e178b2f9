#pragma once
// TensorData: one named tensor read from or written to a weight file (safetensors, .npy/.npz),
// and the element types those files hold, decoded to float32.
//
// dtype names are safetensors' ("F32", "F16", "BF16", "F64", "I64", ..., "BOOL"); .npy
// descriptors map onto them. Values are always float32, row-major (C order) in `shape`.
// Floating types convert on load (F64 values beyond float's range are an error, not infinity);
// integer and bool types convert when ReadOptions::allow_integer is set (the default), and only
// when exact: an integer that float32 cannot represent is an error, never a silent rounding.
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/error.hpp"

namespace r4d::io {

static_assert(std::endian::native == std::endian::little, "r4d's weight files assume a little-endian host");

struct TensorData {
    std::string dtype = "F32";        // the dtype in the file (written files are always F32)
    std::vector<std::int64_t> shape;  // logical shape; {} is a scalar
    std::vector<float> values;        // row-major, product(shape) entries
};

using TensorMap = std::map<std::string, TensorData>;

struct ReadOptions {
    bool allow_integer = true;  // false: integer and bool tensors are an error
};

inline std::string shape_string(const std::vector<std::int64_t>& shape) {
    std::string s = "[";
    for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
    return s + "]";
}

// Element count of a shape; errors on negative extents or overflow.
inline std::int64_t element_count(const std::vector<std::int64_t>& shape, std::string_view where) {
    std::int64_t n = 1;
    for (std::int64_t d : shape) {
        require(d >= 0, where, "negative extent in shape ", shape_string(shape));
        require(d == 0 || n <= std::numeric_limits<std::int64_t>::max() / d, where, "shape ", shape_string(shape),
                " overflows");
        n *= d;
    }
    return n;
}

namespace detail {

struct DtypeInfo {
    std::string_view name;
    int size;       // bytes per element
    char kind;      // 'f' floating, 'i' signed, 'u' unsigned, 'b' bool
};

inline constexpr DtypeInfo dtypes[] = {
    {"F32", 4, 'f'}, {"F16", 2, 'f'}, {"BF16", 2, 'f'}, {"F64", 8, 'f'}, {"I8", 1, 'i'}, {"I16", 2, 'i'},
    {"I32", 4, 'i'}, {"I64", 8, 'i'}, {"U8", 1, 'u'},   {"U16", 2, 'u'}, {"U32", 4, 'u'}, {"U64", 8, 'u'},
    {"BOOL", 1, 'b'},
};

inline const DtypeInfo* find_dtype(std::string_view name) {
    for (const auto& d : dtypes)
        if (d.name == name) return &d;
    return nullptr;
}

template <class T>
T load_le(const unsigned char* p) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return v;
}

// IEEE half to float, subnormals, infinities and NaN included.
inline float half_to_float(std::uint16_t h) {
    const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
    const std::uint32_t exp = (h >> 10) & 0x1fu;
    std::uint32_t mant = h & 0x3ffu;
    std::uint32_t bits;
    if (exp == 0x1f) {
        bits = sign | 0x7f800000u | (mant << 13);
    } else if (exp != 0) {
        bits = sign | ((exp + 112) << 23) | (mant << 13);
    } else if (mant == 0) {
        bits = sign;
    } else {  // subnormal: normalise
        int e = -1;
        do {
            ++e;
            mant <<= 1;
        } while ((mant & 0x400u) == 0);
        bits = sign | (static_cast<std::uint32_t>(112 - e) << 23) | ((mant & 0x3ffu) << 13);
    }
    return std::bit_cast<float>(bits);
}

template <class I>
float exact_integer(I v, std::string_view where) {
    const float f = static_cast<float>(v);
    // The float of an integer type's extreme may lie outside the type: compare in long double.
    const bool exact = static_cast<long double>(f) == static_cast<long double>(v);
    require(exact, where, "integer value ", v, " is not exactly representable as float32");
    return f;
}

}  // namespace detail

inline bool is_floating_dtype(std::string_view dtype) {
    const auto* d = detail::find_dtype(dtype);
    return d && d->kind == 'f';
}

inline int dtype_size(std::string_view dtype, std::string_view where) {
    const auto* d = detail::find_dtype(dtype);
    require(d != nullptr, where, "unknown or unsupported dtype '", dtype, "'");
    return d->size;
}

// Decodes `count` little-endian elements of `dtype` at `bytes` into float32.
inline std::vector<float> decode_values(std::string_view dtype, const unsigned char* bytes, std::int64_t count,
                                        const ReadOptions& options, std::string_view where) {
    const auto* d = detail::find_dtype(dtype);
    require(d != nullptr, where, "unknown or unsupported dtype '", dtype, "'");
    require(d->kind == 'f' || options.allow_integer, where, "dtype ", dtype,
            " is an integer type and integer tensors were not allowed");
    std::vector<float> out(static_cast<std::size_t>(count));
    const std::size_t n = out.size();
    using detail::load_le;
    if (dtype == "F32") {
        if (n) std::memcpy(out.data(), bytes, n * 4);
    } else if (dtype == "F16") {
        for (std::size_t i = 0; i < n; ++i) out[i] = detail::half_to_float(load_le<std::uint16_t>(bytes + 2 * i));
    } else if (dtype == "BF16") {
        for (std::size_t i = 0; i < n; ++i)
            out[i] = std::bit_cast<float>(static_cast<std::uint32_t>(load_le<std::uint16_t>(bytes + 2 * i)) << 16);
    } else if (dtype == "F64") {
        for (std::size_t i = 0; i < n; ++i) {
            const double v = load_le<double>(bytes + 8 * i);
            require(!std::isfinite(v) || std::abs(v) <= std::numeric_limits<float>::max(), where, "F64 value ", v,
                    " is beyond float32's range");
            out[i] = static_cast<float>(v);
        }
    } else if (dtype == "BOOL") {
        for (std::size_t i = 0; i < n; ++i) {
            require(bytes[i] <= 1, where, "BOOL byte ", int(bytes[i]), " is neither 0 nor 1");
            out[i] = bytes[i];
        }
    } else {
        for (std::size_t i = 0; i < n; ++i) {
            const unsigned char* p = bytes + static_cast<std::size_t>(d->size) * i;
            switch (d->size * (d->kind == 'i' ? 1 : -1)) {
                case 1: out[i] = static_cast<float>(static_cast<std::int8_t>(*p)); break;
                case 2: out[i] = static_cast<float>(load_le<std::int16_t>(p)); break;
                case 4: out[i] = detail::exact_integer(load_le<std::int32_t>(p), where); break;
                case 8: out[i] = detail::exact_integer(load_le<std::int64_t>(p), where); break;
                case -1: out[i] = static_cast<float>(*p); break;
                case -2: out[i] = static_cast<float>(load_le<std::uint16_t>(p)); break;
                case -4: out[i] = detail::exact_integer(load_le<std::uint32_t>(p), where); break;
                case -8: out[i] = detail::exact_integer(load_le<std::uint64_t>(p), where); break;
            }
        }
    }
    return out;
}

}  // namespace r4d::io

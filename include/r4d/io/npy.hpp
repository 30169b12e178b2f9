#pragma once
// NumPy .npy read and write, and .npz read (a zip archive of .npy files).
//
// .npy (numpy.lib.format): "\x93NUMPY", major and minor version bytes, the header length
// (2 bytes little-endian in version 1.0, 4 bytes in 2.0 and 3.0), then a Python dict literal
// {'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), } padded with spaces and '\n', then
// the raw data. Read: versions 1.0, 2.0 and 3.0; C and Fortran order (Fortran data is reordered
// to C order); floating ('f2', 'f4', 'f8'), integer ('i1'...'i8', 'u1'...'u8') and bool ('b1')
// descriptors of either byte order, decoded to float32 as tensor_data.hpp describes. Object
// arrays ('|O', they need pickle) and structured dtypes are refused. The data must be exactly
// product(shape) elements: a truncated or overlong file is an error.
// Write: '<f4', C order, version 1.0 (2.0 when the header needs it), aligned to 64 bytes as
// numpy does, atomically.
// .npz: entries "name.npy" become tensors "name"; stored and deflated (numpy.savez_compressed)
// entries are read, with their CRC-32 checked (zlib, which libpng already brings).
#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <zlib.h>

#include "r4d/core/error.hpp"
#include "r4d/io/atomic_file.hpp"
#include "r4d/io/file.hpp"
#include "r4d/io/safetensors.hpp"
#include "r4d/io/tensor_data.hpp"

namespace r4d::io {

namespace detail {

inline constexpr std::string_view npy_magic = "\x93NUMPY";

// A minimal reader of the Python literal numpy writes as the .npy header.
class NpyHeaderParser {
public:
    NpyHeaderParser(std::string_view text, std::string where) : s_(text), where_(std::move(where)) {}

    void parse(std::string& descr, bool& fortran, std::vector<std::int64_t>& shape) {
        bool has_descr = false, has_order = false, has_shape = false;
        expect('{');
        while (true) {
            skip();
            if (peek() == '}') break;
            const std::string key = string_literal();
            expect(':');
            skip();
            if (key == "descr") {
                require(peek() == '\'' || peek() == '"', where_, "descr ", peek() == '[' ?
                        "is a structured dtype, which is not supported" : "must be a string");
                descr = string_literal();
                has_descr = true;
            } else if (key == "fortran_order") {
                fortran = boolean();
                has_order = true;
            } else if (key == "shape") {
                shape = tuple();
                has_shape = true;
            } else {
                fail("unexpected key '" + key + "' in header");
            }
            skip();
            if (peek() == ',') {
                ++i_;
                continue;
            }
            skip();
            require(peek() == '}', where_, "expected ',' or '}' in header at byte ", i_);
        }
        ++i_;
        for (; i_ < s_.size(); ++i_)
            require(std::isspace(static_cast<unsigned char>(s_[i_])), where_, "unexpected text after header dict");
        require(has_descr && has_order && has_shape, where_, "header dict must have 'descr', 'fortran_order' and 'shape'");
    }

private:
    [[noreturn]] void fail(const std::string& what) const { throw Error(where_, "bad header dict: " + what); }
    char peek() const { return i_ < s_.size() ? s_[i_] : '\0'; }
    void skip() {
        while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
    }
    void expect(char c) {
        skip();
        if (peek() != c) fail(std::string("expected '") + c + "' at byte " + std::to_string(i_));
        ++i_;
    }
    std::string string_literal() {
        skip();
        const char q = peek();
        if (q != '\'' && q != '"') fail("expected a quoted string at byte " + std::to_string(i_));
        const std::size_t end = s_.find(q, i_ + 1);
        if (end == std::string_view::npos) fail("unterminated string");
        std::string v(s_.substr(i_ + 1, end - i_ - 1));
        i_ = end + 1;
        return v;
    }
    bool boolean() {
        if (s_.substr(i_, 4) == "True") return i_ += 4, true;
        if (s_.substr(i_, 5) == "False") return i_ += 5, false;
        fail("fortran_order must be True or False");
    }
    std::vector<std::int64_t> tuple() {
        std::vector<std::int64_t> v;
        expect('(');
        while (true) {
            skip();
            if (peek() == ')') break;
            if (!std::isdigit(static_cast<unsigned char>(peek()))) fail("shape must be a tuple of non-negative integers");
            std::int64_t d = 0;
            while (std::isdigit(static_cast<unsigned char>(peek()))) {
                if (d > (std::numeric_limits<std::int64_t>::max() - 9) / 10) fail("shape extent too large");
                d = d * 10 + (s_[i_++] - '0');
            }
            v.push_back(d);
            skip();
            if (peek() == ',') ++i_;
            else if (peek() != ')') fail("expected ',' or ')' in shape");
        }
        ++i_;
        return v;
    }

    std::string_view s_;
    std::string where_;
    std::size_t i_ = 0;
};

// numpy descriptor ('<f4', '|b1', '>i8') to a safetensors dtype name and whether bytes need a swap.
inline std::pair<std::string, bool> npy_dtype(const std::string& descr, const std::string& where) {
    require(descr != "|O" && descr != "O" && descr.find('O') == std::string::npos, where,
            "object arrays (descr '", descr, "') are refused: they need pickle");
    require(descr.size() >= 3, where, "unsupported descr '", descr, "'");
    const char order = descr[0];
    require(order == '<' || order == '>' || order == '|' || order == '=', where, "unsupported byte order in descr '",
            descr, "'");
    const std::string type = descr.substr(1);
    static const std::pair<std::string_view, std::string_view> table[] = {
        {"f2", "F16"}, {"f4", "F32"}, {"f8", "F64"}, {"i1", "I8"},  {"i2", "I16"}, {"i4", "I32"},
        {"i8", "I64"}, {"u1", "U8"},  {"u2", "U16"}, {"u4", "U32"}, {"u8", "U64"}, {"b1", "BOOL"},
    };
    for (const auto& [np, st] : table)
        if (type == np) return {std::string(st), order == '>' && type.back() != '1'};
    throw Error(where, "unsupported descr '" + descr + "'");
}

}  // namespace detail

// Parses a whole .npy file held in `bytes`; `source` names it in errors.
inline TensorData parse_npy(std::string_view bytes, std::string_view source = "npy", const ReadOptions& options = {}) {
    const std::string src(source);
    require(bytes.size() >= 10 && bytes.substr(0, 6) == detail::npy_magic, src,
            "not a .npy file (bad magic; expected \\x93NUMPY)");
    const int major = static_cast<unsigned char>(bytes[6]), minor = static_cast<unsigned char>(bytes[7]);
    require((major == 1 || major == 2 || major == 3) && minor == 0, src, "unsupported .npy version ", major, ".",
            minor);
    const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
    const std::size_t len_bytes = major == 1 ? 2 : 4;
    require(bytes.size() >= 8 + len_bytes, src, "file ends inside the header length");
    const std::size_t header_len =
        major == 1 ? detail::load_le<std::uint16_t>(raw + 8) : detail::load_le<std::uint32_t>(raw + 8);
    const std::size_t data_start = 8 + len_bytes + header_len;
    require(data_start <= bytes.size(), src, "header length ", header_len, " runs past the end of the file");

    TensorData t;
    std::string descr;
    bool fortran = false;
    detail::NpyHeaderParser(bytes.substr(8 + len_bytes, header_len), src).parse(descr, fortran, t.shape);
    const auto [dtype, swap] = detail::npy_dtype(descr, src);
    t.dtype = dtype;
    const int size = dtype_size(t.dtype, src);
    const std::int64_t count = element_count(t.shape, src);
    const std::size_t available = bytes.size() - data_start;
    require(static_cast<std::uint64_t>(count) <= available / static_cast<std::size_t>(size) &&
                static_cast<std::size_t>(count) * static_cast<std::size_t>(size) == available,
            src, "shape ", shape_string(t.shape), " of ", descr, " needs ", count, " x ", size, " data bytes, file has ",
            available);

    std::string data(bytes.substr(data_start));
    if (swap)
        for (std::size_t i = 0; i < data.size(); i += static_cast<std::size_t>(size))
            std::reverse(data.begin() + static_cast<std::ptrdiff_t>(i),
                         data.begin() + static_cast<std::ptrdiff_t>(i) + size);
    t.values = decode_values(t.dtype, reinterpret_cast<const unsigned char*>(data.data()), count, options, src);

    // File order: first axis fastest; reorder to C order. An empty array has nothing to reorder,
    // and its other extents may be far too large for strides (fuzz_npy found one).
    if (fortran && t.shape.size() > 1 && count > 0) {
        const std::size_t rank = t.shape.size();
        std::vector<std::int64_t> stride(rank, 1), index(rank, 0);
        for (std::size_t a = rank - 1; a > 0; --a) stride[a - 1] = stride[a] * t.shape[a];
        std::vector<float> c_order(t.values.size());
        std::int64_t offset = 0;
        for (float v : t.values) {
            c_order[static_cast<std::size_t>(offset)] = v;
            for (std::size_t a = 0; a < rank; ++a) {  // increment the multi-index, first axis fastest
                offset += stride[a];
                if (++index[a] < t.shape[a]) break;
                offset -= stride[a] * t.shape[a];
                index[a] = 0;
            }
        }
        t.values = std::move(c_order);
    }
    return t;
}

inline TensorData read_npy(const std::filesystem::path& path, const ReadOptions& options = {}) {
    return parse_npy(read_file(path, ".npy file"), path.string(), options);
}

// The bytes of a .npy file holding `t` as '<f4' in C order.
inline std::string serialize_npy(const TensorData& t) {
    const std::int64_t count = element_count(t.shape, "write_npy");
    require(count == static_cast<std::int64_t>(t.values.size()), "write_npy", "shape ", shape_string(t.shape), " (",
            count, " values) but ", t.values.size(), " values");
    std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
    for (std::size_t i = 0; i < t.shape.size(); ++i) dict += (i ? ", " : "") + std::to_string(t.shape[i]);
    dict += t.shape.size() == 1 ? ",), }" : "), }";  // Python's tuple repr: (), (3,), (3, 4)
    // numpy pads the header with spaces and '\n' so that the data starts at a multiple of 64 bytes.
    const auto padded = [&](std::size_t prefix) { return (prefix + dict.size() + 1 + 63) / 64 * 64; };
    const bool v1 = padded(10) - 10 <= 65535;  // version 1.0's header length is 2 bytes
    const std::size_t prefix = v1 ? 10 : 12;
    const std::size_t total = padded(prefix);
    dict.append(total - prefix - dict.size() - 1, ' ');
    dict += '\n';

    std::string bytes(detail::npy_magic);
    bytes += static_cast<char>(v1 ? 1 : 2);
    bytes += '\0';
    const std::uint32_t len = static_cast<std::uint32_t>(dict.size());
    bytes.append(reinterpret_cast<const char*>(&len), v1 ? 2 : 4);
    bytes += dict;
    bytes.append(reinterpret_cast<const char*>(t.values.data()), t.values.size() * sizeof(float));
    return bytes;
}

inline void write_npy(const std::filesystem::path& path, const TensorData& t) {
    const std::string bytes = serialize_npy(t);
    write_atomically(path, [&](std::ostream& out) { out.write(bytes.data(), static_cast<std::streamsize>(bytes.size())); });
}

namespace detail {

inline std::string inflate_raw(std::string_view in, std::size_t out_size, const std::string& where) {
    std::string out(out_size, '\0');
    z_stream z{};
    require(inflateInit2(&z, -MAX_WBITS) == Z_OK, where, "zlib initialisation failed");
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
    z.avail_in = static_cast<uInt>(in.size());
    z.next_out = reinterpret_cast<Bytef*>(out.data());
    z.avail_out = static_cast<uInt>(out.size());
    const int rc = inflate(&z, Z_FINISH);
    const std::size_t produced = out.size() - z.avail_out;
    inflateEnd(&z);
    require(rc == Z_STREAM_END && produced == out_size, where, "corrupt deflated data (zlib code ", rc, ", ",
            produced, " of ", out_size, " bytes)");
    return out;
}

}  // namespace detail

// Parses a whole .npz (zip) archive held in `bytes`: every "name.npy" entry becomes tensor "name".
inline TensorMap parse_npz(std::string_view bytes, std::string_view source = "npz", const ReadOptions& options = {}) {
    const std::string src(source);
    const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
    using detail::load_le;
    // The end-of-central-directory record: the last "PK\5\6" within 22 + 65535 bytes of the end.
    require(bytes.size() >= 22, src, "not a zip archive (too short)");
    std::size_t eocd = std::string_view::npos;
    for (std::size_t i = bytes.size() - 22 + 1; i-- > 0 && bytes.size() - i <= 22 + 65535;)
        if (load_le<std::uint32_t>(raw + i) == 0x06054b50u) {
            eocd = i;
            break;
        }
    require(eocd != std::string_view::npos, src, "not a zip archive (no end of central directory)");
    const std::size_t entries = load_le<std::uint16_t>(raw + eocd + 10);
    const std::uint64_t dir_size = load_le<std::uint32_t>(raw + eocd + 12);
    const std::uint64_t dir_offset = load_le<std::uint32_t>(raw + eocd + 16);
    require(entries != 0xffff && dir_offset != 0xffffffffu, src, "zip64 archives are not supported");
    require(dir_offset + dir_size <= eocd, src, "central directory lies outside the archive");

    TensorMap out;
    std::size_t p = static_cast<std::size_t>(dir_offset);
    for (std::size_t e = 0; e < entries; ++e) {
        require(p + 46 <= eocd && load_le<std::uint32_t>(raw + p) == 0x02014b50u, src, "corrupt central directory entry ",
                e);
        const std::uint16_t flags = load_le<std::uint16_t>(raw + p + 8);
        const std::uint16_t method = load_le<std::uint16_t>(raw + p + 10);
        const std::uint32_t crc = load_le<std::uint32_t>(raw + p + 16);
        std::uint64_t packed = load_le<std::uint32_t>(raw + p + 20);
        std::uint64_t unpacked = load_le<std::uint32_t>(raw + p + 24);
        const std::size_t name_len = load_le<std::uint16_t>(raw + p + 28);
        const std::size_t extra_len = load_le<std::uint16_t>(raw + p + 30);
        const std::size_t comment_len = load_le<std::uint16_t>(raw + p + 32);
        std::uint64_t local = load_le<std::uint32_t>(raw + p + 42);
        require(p + 46 + name_len + extra_len + comment_len <= eocd, src, "corrupt central directory entry ", e);
        const std::string name(bytes.substr(p + 46, name_len));
        const std::string where = src + ": entry '" + name + "'";
        // zip64 extra field (id 1): 64-bit values for those fields that hold 0xffffffff.
        const std::size_t extra_end = p + 46 + name_len + extra_len;
        for (std::size_t x = p + 46 + name_len; x + 4 <= extra_end;) {
            const std::uint16_t id = load_le<std::uint16_t>(raw + x), len = load_le<std::uint16_t>(raw + x + 2);
            require(x + 4 + len <= extra_end, where, "corrupt zip64 extra field");
            if (id == 1) {
                std::size_t q = x + 4;
                for (std::uint64_t* field : {&unpacked, &packed, &local})
                    if (*field == 0xffffffffu && q + 8 <= x + 4 + len) *field = load_le<std::uint64_t>(raw + q), q += 8;
            }
            x += 4 + len;
        }
        p += 46 + name_len + extra_len + comment_len;

        require((flags & 1) == 0, where, "encrypted entries are not supported");
        require(method == 0 || method == 8, where, "compression method ", method,
                " is not supported (only stored and deflated)");
        // Written without sums that could wrap around for 64-bit offsets.
        require(local <= bytes.size() && bytes.size() - local >= 30 &&
                    load_le<std::uint32_t>(raw + local) == 0x04034b50u,
                where, "corrupt local header");
        const std::uint64_t data = local + 30 + load_le<std::uint16_t>(raw + local + 26) +
                                   load_le<std::uint16_t>(raw + local + 28);
        require(data <= bytes.size() && packed <= bytes.size() - data, where, "data runs past the end of the archive");
        // DEFLATE cannot compress beyond 1032:1; a larger claimed size is corrupt (and would be
        // allocated before inflating).
        require(method == 8 ? unpacked <= packed * 1032 + 64 : unpacked == packed, where, "uncompressed size ",
                unpacked, " is impossible for ", packed, " stored bytes");
        const std::string_view stored = bytes.substr(static_cast<std::size_t>(data), static_cast<std::size_t>(packed));
        const std::string content = method == 0 ? std::string(stored)
                                                : detail::inflate_raw(stored, static_cast<std::size_t>(unpacked), where);
        require(content.size() == unpacked, where, "size ", content.size(), " differs from the directory's ", unpacked);
        const auto actual_crc = crc32(0L, reinterpret_cast<const Bytef*>(content.data()), static_cast<uInt>(content.size()));
        require(actual_crc == crc, where, "CRC-32 mismatch: the entry is corrupt");

        if (name.size() < 4 || name.substr(name.size() - 4) != ".npy") continue;  // not an array
        const std::string key = name.substr(0, name.size() - 4);
        require(!out.count(key), where, "array '", key, "' appears twice");
        out.emplace(key, parse_npy(content, where, options));
    }
    return out;
}

inline TensorMap read_npz(const std::filesystem::path& path, const ReadOptions& options = {}) {
    return parse_npz(read_file(path, ".npz file"), path.string(), options);
}

}  // namespace r4d::io

#pragma once
// safetensors read and write, with the rules of the format's reference implementation
// (huggingface/safetensors):
//   bytes 0-7   N, the header size, unsigned 64-bit little-endian; N <= 100'000'000
//   bytes 8..   N bytes of UTF-8 JSON starting with '{' (trailing spaces allowed):
//               {"name": {"dtype": "F32", "shape": [2, 3], "data_offsets": [begin, end]}, ...,
//                "__metadata__": {"key": "string value", ...}}   (metadata optional)
//   the rest    the data buffer; offsets are relative to its start. Tensors, sorted by offset, must
//               tile it exactly: the first begins at 0, each begins where the previous ends (no
//               holes, no overlaps), the last ends at the end of the file, and end - begin equals
//               product(shape) * dtype size.
// Every violation is an r4d::Error naming the source, the tensor (when there is one) and the rule.
// Reading converts every tensor to float32 (see tensor_data.hpp). Writing stores F32 tensors in
// name order with the header padded with spaces to a multiple of 8 bytes (as the reference
// implementation does), through write_atomically: deterministic bytes, never a half-written file.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "r4d/core/error.hpp"
#include "r4d/io/atomic_file.hpp"
#include "r4d/io/file.hpp"
#include "r4d/io/tensor_data.hpp"

namespace r4d::io {

struct SafeTensors {
    TensorMap tensors;
    std::map<std::string, std::string> metadata;
};

inline constexpr std::uint64_t safetensors_max_header = 100'000'000;

namespace detail {

inline std::int64_t json_int(const nlohmann::json& v, const std::string& where, std::string_view what) {
    require(v.is_number_integer(), where, what, " must be a non-negative integer, got ", v.dump());
    require(v.is_number_unsigned() || v.get<std::int64_t>() >= 0, where, what, " must be non-negative, got ",
            v.dump());
    const std::uint64_t u = v.get<std::uint64_t>();
    require(u <= static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()), where, what, " too large: ",
            v.dump());
    return static_cast<std::int64_t>(u);
}

}  // namespace detail

// Parses a whole safetensors file held in `bytes`; `source` names it in errors.
inline SafeTensors parse_safetensors(std::string_view bytes, std::string_view source = "safetensors",
                                     const ReadOptions& options = {}) {
    const std::string src(source);
    require(bytes.size() >= 8, src, "file of ", bytes.size(), " bytes is shorter than the 8-byte header size");
    const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
    const std::uint64_t n = detail::load_le<std::uint64_t>(raw);
    require(n <= safetensors_max_header, src, "header size ", n, " exceeds the limit of ", safetensors_max_header,
            " bytes");
    require(n <= bytes.size() - 8, src, "header size ", n, " runs past the end of the file (", bytes.size() - 8,
            " bytes after the size field)");
    require(n > 0 && bytes[8] == '{', src, "header must be a JSON object starting with '{'");

    // A repeated tensor name would silently replace the first; refuse it while parsing.
    // Nesting deeper than a tensor's shape list is refused too: a deeply nested value would
    // otherwise be built (and printed in messages) recursively.
    std::set<std::string> seen;
    std::string duplicate;
    bool too_deep = false;
    const nlohmann::json::parser_callback_t note_duplicates = [&](int depth, nlohmann::json::parse_event_t event,
                                                                  nlohmann::json& parsed) {
        using Event = nlohmann::json::parse_event_t;
        if ((event == Event::object_start || event == Event::array_start) && depth >= 3) {
            too_deep = true;
            return false;
        }
        if (event == Event::key && depth == 1 && !seen.insert(parsed.get<std::string>()).second)
            duplicate = parsed.get<std::string>();
        return true;
    };
    nlohmann::json header;
    try {
        header = nlohmann::json::parse(bytes.substr(8, n), note_duplicates);
    } catch (const nlohmann::json::exception& e) {
        throw Error(src, std::string("header is not valid JSON: ") + e.what());
    }
    require(!too_deep, src, "header nests deeper than a tensor's shape list");
    require(header.is_object(), src, "header must be a JSON object");
    require(duplicate.empty(), src, "tensor '", duplicate, "' appears twice in the header");

    SafeTensors out;
    struct Extent {
        std::int64_t begin, end;
        std::string name;
    };
    std::vector<Extent> extents;
    const std::int64_t buffer = static_cast<std::int64_t>(bytes.size() - 8 - n);
    const unsigned char* data = raw + 8 + n;

    for (const auto& [name, info] : header.items()) {
        if (name == "__metadata__") {
            require(info.is_object(), src, "__metadata__ must be an object of strings");
            for (const auto& [key, value] : info.items()) {
                require(value.is_string(), src, "__metadata__ '", key, "' must be a string, got ", value.dump());
                out.metadata[key] = value.get<std::string>();
            }
            continue;
        }
        const std::string where = src + ": tensor '" + name + "'";
        require(info.is_object(), where, "entry must be an object with dtype, shape and data_offsets");
        require(info.contains("dtype") && info["dtype"].is_string(), where, "missing or non-string 'dtype'");
        require(info.contains("shape") && info["shape"].is_array(), where, "missing or non-array 'shape'");
        require(info.contains("data_offsets") && info["data_offsets"].is_array() && info["data_offsets"].size() == 2,
                where, "'data_offsets' must be an array [begin, end]");
        TensorData t;
        t.dtype = info["dtype"].get<std::string>();
        for (const auto& d : info["shape"]) t.shape.push_back(detail::json_int(d, where, "shape extent"));
        const std::int64_t begin = detail::json_int(info["data_offsets"][0], where, "data_offsets[0]");
        const std::int64_t end = detail::json_int(info["data_offsets"][1], where, "data_offsets[1]");
        require(begin <= end, where, "data_offsets [", begin, ", ", end, "] end before they begin");
        require(end <= buffer, where, "data_offsets [", begin, ", ", end, "] run past the data buffer of ", buffer,
                " bytes");
        const int size = dtype_size(t.dtype, where);
        const std::int64_t count = element_count(t.shape, where);
        require(count <= (end - begin) / size && count * size == end - begin, where, "shape ", shape_string(t.shape),
                " of ", t.dtype, " needs ", count, " x ", size, " bytes but data_offsets [", begin, ", ", end,
                "] hold ", end - begin);
        t.values = decode_values(t.dtype, data + begin, count, options, where);
        extents.push_back({begin, end, name});
        out.tensors.emplace(name, std::move(t));
    }

    // The tensors must tile the data buffer exactly.
    std::sort(extents.begin(), extents.end(),
              [](const Extent& a, const Extent& b) { return std::tie(a.begin, a.end) < std::tie(b.begin, b.end); });
    std::int64_t expected = 0;
    const std::string* previous = nullptr;
    for (const Extent& e : extents) {
        require(e.begin <= expected, src + ": tensor '" + e.name + "'", "data_offsets [", e.begin, ", ", e.end,
                "] leave a hole: bytes [", expected, ", ", e.begin, ") belong to no tensor");
        require(e.begin >= expected, src + ": tensor '" + e.name + "'", "data_offsets [", e.begin, ", ", e.end,
                "] overlap tensor '", previous ? *previous : std::string(), "' which ends at ", expected);
        expected = e.end;
        previous = &e.name;
    }
    require(expected == buffer, src, "data buffer has ", buffer, " bytes but the tensors cover only ", expected,
            " (trailing bytes belong to no tensor)");
    return out;
}

inline SafeTensors read_safetensors(const std::filesystem::path& path, const ReadOptions& options = {}) {
    return parse_safetensors(read_file(path, "safetensors file"), path.string(), options);
}

// The bytes of a safetensors file holding `st` (all tensors as F32).
inline std::string serialize_safetensors(const SafeTensors& st) {
    constexpr const char* where = "write_safetensors";
    nlohmann::json header = nlohmann::json::object();
    std::int64_t offset = 0;
    for (const auto& [name, t] : st.tensors) {  // std::map: sorted names, deterministic offsets
        require(!name.empty() && name != "__metadata__", where, "invalid tensor name '", name, "'");
        const std::int64_t count = element_count(t.shape, where);
        require(count == static_cast<std::int64_t>(t.values.size()), where, ": tensor '", name, "' has shape ",
                shape_string(t.shape), " (", count, " values) but ", t.values.size(), " values");
        header[name] = {{"dtype", "F32"}, {"shape", t.shape}, {"data_offsets", {offset, offset + 4 * count}}};
        offset += 4 * count;
    }
    if (!st.metadata.empty()) header["__metadata__"] = st.metadata;
    std::string text = header.dump();
    text.append((8 - text.size() % 8) % 8, ' ');

    std::string bytes(8, '\0');
    const std::uint64_t n = text.size();
    std::memcpy(bytes.data(), &n, 8);
    bytes += text;
    bytes.reserve(bytes.size() + static_cast<std::size_t>(offset));
    for (const auto& [name, t] : st.tensors)
        bytes.append(reinterpret_cast<const char*>(t.values.data()), t.values.size() * sizeof(float));
    return bytes;
}

inline void write_safetensors(const std::filesystem::path& path, const SafeTensors& st) {
    const std::string bytes = serialize_safetensors(st);
    write_atomically(path, [&](std::ostream& out) { out.write(bytes.data(), static_cast<std::streamsize>(bytes.size())); });
}

}  // namespace r4d::io

// fuzz_npy: io::parse_npy and io::parse_npz on arbitrary bytes (one input feeds both: an .npz is
// a zip of .npy files). A successful .npy parse survives serialize -> parse bit for bit.
#include <r4d/io/npy.hpp>

#include <cstring>

#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace r4d;
    const std::string_view bytes = fuzz::as_text(data, size);
    fuzz::guard([&] {
        const io::TensorData t = io::parse_npy(bytes, "fuzz.npy");
        fuzz::check(io::element_count(t.shape, "npy") == static_cast<std::int64_t>(t.values.size()),
                    "values do not match the shape");
        const io::TensorData u = io::parse_npy(io::serialize_npy(t), "written.npy");
        fuzz::check(u.shape == t.shape && u.values.size() == t.values.size() &&
                        (t.values.empty() ||
                         std::memcmp(u.values.data(), t.values.data(), t.values.size() * sizeof(float)) == 0),
                    "serialize -> parse changed the array");
    });
    fuzz::guard([&] {
        for (const auto& [name, t] : io::parse_npz(bytes, "fuzz.npz"))
            fuzz::check(io::element_count(t.shape, name) == static_cast<std::int64_t>(t.values.size()),
                        "npz entry values do not match the shape");
    });
    return 0;
}

// fuzz_safetensors: io::parse_safetensors on arbitrary bytes. A successful parse holds
// product(shape) values per tensor and survives serialize -> parse with the same values, bit
// for bit (NaN payloads included: everything is F32 after reading).
#include <r4d/io/safetensors.hpp>

#include <cstring>

#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace r4d;
    fuzz::guard([&] {
        const io::SafeTensors st = io::parse_safetensors(fuzz::as_text(data, size), "fuzz.safetensors");
        for (const auto& [name, t] : st.tensors)
            fuzz::check(io::element_count(t.shape, name) == static_cast<std::int64_t>(t.values.size()),
                        "tensor values do not match its shape");
        const io::SafeTensors back = io::parse_safetensors(io::serialize_safetensors(st), "written.safetensors");
        fuzz::check(back.metadata == st.metadata && back.tensors.size() == st.tensors.size(),
                    "serialize -> parse changed the file");
        for (const auto& [name, t] : st.tensors) {
            const io::TensorData& u = back.tensors.at(name);
            fuzz::check(u.shape == t.shape && u.values.size() == t.values.size() &&
                            (t.values.empty() ||
                             std::memcmp(u.values.data(), t.values.data(), t.values.size() * sizeof(float)) == 0),
                        "serialize -> parse changed a tensor");
        }
    });
    return 0;
}

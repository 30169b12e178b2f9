#include <doctest/doctest.h>

#include <r4d/io/safetensors.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "../test_util.hpp"

using namespace r4d;
using io::parse_safetensors;

namespace {

// A safetensors file from a header text and raw data bytes.
std::string file(const std::string& header, const std::string& data = "") {
    std::string bytes(8, '\0');
    const std::uint64_t n = header.size();
    std::memcpy(bytes.data(), &n, 8);
    return bytes + header + data;
}

template <class T>
std::string raw(std::initializer_list<T> values) {
    std::string s;
    for (T v : values) s.append(reinterpret_cast<const char*>(&v), sizeof(T));
    return s;
}

std::string one_f32(const std::string& shape, const std::string& offsets) {
    return R"({"t":{"dtype":"F32","shape":)" + shape + R"(,"data_offsets":)" + offsets + "}}";
}

}  // namespace

TEST_CASE("safetensors written by Python (json + struct + numpy) read back") {
    const auto st = io::read_safetensors(test::source_dir() / "tests/fixtures/roi/roi_align.safetensors");
    CHECK(st.tensors.size() == 28);
    const auto& input = st.tensors.at("input");
    CHECK(input.dtype == "F32");
    CHECK(input.shape == std::vector<std::int64_t>{2, 8, 13, 17});
    CHECK(input.values.size() == 2 * 8 * 13 * 17);
    CHECK(st.metadata.at("torchvision").starts_with("0.14"));
    CHECK(st.tensors.at("boxes.0").shape == std::vector<std::int64_t>{13, 5});
}

TEST_CASE("safetensors round trip is exact, padded, deterministic and atomic") {
    io::SafeTensors st;
    st.tensors["b.weight"] = {"F32", {2, 3}, {1, -2, 3.5f, 0, 1e-30f, 7}};
    st.tensors["a"] = {"F32", {}, {4.25f}};
    st.tensors["empty"] = {"F32", {0, 4}, {}};
    st.metadata["format"] = "pt";
    const std::string bytes = io::serialize_safetensors(st);
    std::uint64_t n = 0;
    std::memcpy(&n, bytes.data(), 8);
    CHECK(n % 8 == 0);
    CHECK(bytes[8] == '{');
    CHECK(bytes.size() == 8 + n + 4 * 7);
    CHECK(io::serialize_safetensors(st) == bytes);

    const auto path = std::filesystem::temp_directory_path() / "r4d_test_roundtrip.safetensors";
    io::write_safetensors(path, st);
    CHECK_FALSE(std::filesystem::exists(path.string() + ".tmp"));
    const auto back = io::read_safetensors(path);
    CHECK(back.metadata == st.metadata);
    REQUIRE(back.tensors.size() == 3);
    for (const auto& [name, t] : st.tensors) {
        CHECK(back.tensors.at(name).shape == t.shape);
        CHECK(back.tensors.at(name).values == t.values);
    }
    std::filesystem::remove(path);
    st.tensors["bad"] = {"F32", {2, 2}, {1, 2, 3}};
    CHECK_THROWS_WITH_AS(io::serialize_safetensors(st), doctest::Contains("tensor 'bad' has shape [2, 2]"), r4d::Error);
}

TEST_CASE("safetensors converts F16, BF16, F64 and integer dtypes to float") {
    const std::string header = R"({"h":{"dtype":"F16","shape":[4],"data_offsets":[0,8]},)"
                               R"("b":{"dtype":"BF16","shape":[2],"data_offsets":[8,12]},)"
                               R"("d":{"dtype":"F64","shape":[1],"data_offsets":[12,20]},)"
                               R"("i":{"dtype":"I64","shape":[2],"data_offsets":[20,36]},)"
                               R"("u":{"dtype":"U8","shape":[1],"data_offsets":[36,37]},)"
                               R"("z":{"dtype":"BOOL","shape":[2],"data_offsets":[37,39]}})";
    const std::string data = raw<std::uint16_t>({0x3C00, 0xC000, 0x0001, 0x7C00}) + raw<std::uint16_t>({0x3F80, 0x4049}) +
                             raw<double>({0.1}) + raw<std::int64_t>({-5, 16777216}) + raw<std::uint8_t>({200}) +
                             raw<std::uint8_t>({0, 1});
    const auto st = parse_safetensors(file(header, data));
    const auto& h = st.tensors.at("h").values;
    CHECK(h[0] == 1.0f);
    CHECK(h[1] == -2.0f);
    CHECK(h[2] == std::ldexp(1.0f, -24));  // smallest subnormal half
    CHECK(std::isinf(h[3]));
    CHECK(st.tensors.at("b").values == std::vector<float>{1.0f, 3.140625f});
    CHECK(st.tensors.at("d").values[0] == 0.1f);
    CHECK(st.tensors.at("i").values == std::vector<float>{-5.0f, 16777216.0f});
    CHECK(st.tensors.at("i").dtype == "I64");
    CHECK(st.tensors.at("u").values[0] == 200.0f);
    CHECK(st.tensors.at("z").values == std::vector<float>{0.0f, 1.0f});

    io::ReadOptions floats_only;
    floats_only.allow_integer = false;
    CHECK_THROWS_WITH_AS(parse_safetensors(file(header, data), "f", floats_only),
                         doctest::Contains("tensor 'i'"), r4d::Error);
    const std::string inexact = R"({"i":{"dtype":"I64","shape":[1],"data_offsets":[0,8]}})";
    CHECK_THROWS_WITH_AS(parse_safetensors(file(inexact, raw<std::int64_t>({16777217}))),
                         doctest::Contains("not exactly representable"), r4d::Error);
    const std::string huge = R"({"d":{"dtype":"F64","shape":[1],"data_offsets":[0,8]}})";
    CHECK_THROWS_WITH_AS(parse_safetensors(file(huge, raw<double>({1e300}))), doctest::Contains("beyond float32"),
                         r4d::Error);
}

TEST_CASE("safetensors header rules") {
    const std::string four = raw<float>({1, 2, 3, 4});
    CHECK(parse_safetensors(file(one_f32("[4]", "[0,16]") + "      ", four)).tensors.at("t").values[3] == 4.0f);

    CHECK_THROWS_WITH_AS(parse_safetensors(std::string(5, '\0'), "x.safetensors"),
                         doctest::Contains("x.safetensors: file of 5 bytes is shorter"), r4d::Error);
    std::string too_large(16, '\0');
    const std::uint64_t big = 100'000'001;
    std::memcpy(too_large.data(), &big, 8);
    CHECK_THROWS_WITH_AS(parse_safetensors(too_large), doctest::Contains("exceeds the limit"), r4d::Error);
    std::string beyond = file(one_f32("[4]", "[0,16]"), four);
    const std::uint64_t longer = beyond.size();
    std::memcpy(beyond.data(), &longer, 8);
    CHECK_THROWS_WITH_AS(parse_safetensors(beyond), doctest::Contains("runs past the end of the file"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(" " + one_f32("[4]", "[0,16]"), four)),
                         doctest::Contains("starting with '{'"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file("{\"t\":", four)), doctest::Contains("not valid JSON"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
                                                R"("t":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})",
                                                raw<float>({1}))),
                         doctest::Contains("'t' appears twice"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(R"({"__metadata__":{"v":1}})")),
                         doctest::Contains("__metadata__ 'v' must be a string"), r4d::Error);
}

TEST_CASE("safetensors data rules name the tensor") {
    const std::string four = raw<float>({1, 2, 3, 4});
    CHECK_THROWS_WITH_AS(parse_safetensors(file(R"({"t":{"dtype":"Q7","shape":[4],"data_offsets":[0,16]}})", four)),
                         doctest::Contains("tensor 't': unknown or unsupported dtype 'Q7'"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(one_f32("[3]", "[0,16]"), four)),
                         doctest::Contains("tensor 't': shape [3] of F32 needs 3 x 4 bytes"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(one_f32("[5]", "[0,20]"), four)),
                         doctest::Contains("run past the data buffer"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(one_f32("[0]", "[8,4]"), four)), doctest::Contains("end before"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(one_f32("[-4]", "[0,16]"), four)),
                         doctest::Contains("must be non-negative"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_safetensors(file(one_f32("[2]", "[0,8]"), four)),
                         doctest::Contains("trailing bytes belong to no tensor"), r4d::Error);
    const std::string hole = R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
                             R"("b":{"dtype":"F32","shape":[2],"data_offsets":[8,16]}})";
    CHECK_THROWS_WITH_AS(parse_safetensors(file(hole, four)),
                         doctest::Contains("tensor 'b': data_offsets [8, 16] leave a hole"), r4d::Error);
    const std::string overlap = R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                                R"("b":{"dtype":"F32","shape":[3],"data_offsets":[4,16]}})";
    CHECK_THROWS_WITH_AS(parse_safetensors(file(overlap, four)), doctest::Contains("overlap tensor 'a'"), r4d::Error);
    const std::string zero_sized = R"({"a":{"dtype":"F32","shape":[0],"data_offsets":[0,0]},)"
                                   R"("b":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}})";
    CHECK(parse_safetensors(file(zero_sized, four)).tensors.at("a").values.empty());
    CHECK_THROWS_WITH_AS(io::read_safetensors("no/such/file.safetensors"), doctest::Contains("safetensors file not found"),
                         r4d::Error);
}

#include <doctest/doctest.h>

#include <r4d/io/npy.hpp>

#include <cstring>
#include <filesystem>

#include "../test_util.hpp"

using namespace r4d;
using io::parse_npy;

namespace {

std::filesystem::path fixture(const std::string& name) { return test::source_dir() / "tests/fixtures/roi" / name; }

// A .npy file of the given version with header dict `dict` and raw `data`.
std::string npy(int major, const std::string& dict, const std::string& data) {
    std::string bytes = "\x93NUMPY";
    bytes += char(major);
    bytes += '\0';
    const std::uint32_t len = std::uint32_t(dict.size() + 1);
    bytes.append(reinterpret_cast<const char*>(&len), major == 1 ? 2 : 4);
    return bytes + dict + "\n" + data;
}

template <class T>
std::string raw(std::initializer_list<T> values) {
    std::string s;
    for (T v : values) s.append(reinterpret_cast<const char*>(&v), sizeof(T));
    return s;
}

std::vector<float> arange(int n, float scale, float offset) {
    std::vector<float> v;
    for (int i = 0; i < n; ++i) v.push_back(float(i) * scale + offset);
    return v;
}

}  // namespace

TEST_CASE("npy files written by numpy read back") {
    const auto a = io::read_npy(fixture("numpy_f4_c.npy"));
    CHECK(a.dtype == "F32");
    CHECK(a.shape == std::vector<std::int64_t>{3, 4});
    CHECK(a.values == arange(12, 0.5f, -1.0f));
    const auto f = io::read_npy(fixture("numpy_f8_fortran.npy"));  // Fortran order, reordered to C
    CHECK(f.dtype == "F64");
    CHECK(f.shape == std::vector<std::int64_t>{2, 3, 4});
    CHECK(f.values == arange(24, 1.0f / 8, 0.0f));
    CHECK(io::read_npy(fixture("numpy_i8.npy")).values == arange(6, 1.0f, -3.0f));
    CHECK(io::read_npy(fixture("numpy_bool.npy")).values == std::vector<float>{1, 0, 1});
    const auto s = io::read_npy(fixture("numpy_scalar.npy"));
    CHECK(s.shape.empty());
    CHECK(s.values == std::vector<float>{2.5f});
    io::ReadOptions floats_only;
    floats_only.allow_integer = false;
    CHECK_THROWS_WITH_AS(io::read_npy(fixture("numpy_i8.npy"), floats_only), doctest::Contains("integer"), r4d::Error);
}

TEST_CASE("npy writer matches numpy byte for byte and round-trips") {
    const io::TensorData t{"F32", {3, 4}, arange(12, 0.5f, -1.0f)};
    CHECK(io::serialize_npy(t) == io::read_file(fixture("numpy_f4_c.npy")));
    const auto path = std::filesystem::temp_directory_path() / "r4d_test_roundtrip.npy";
    for (const auto& shape : {std::vector<std::int64_t>{}, {5}, {1, 2, 3}}) {
        const io::TensorData u{"F32", shape, arange(int(io::element_count(shape, "t")), -0.25f, 3.0f)};
        io::write_npy(path, u);
        const auto back = io::read_npy(path);
        CHECK(back.shape == shape);
        CHECK(back.values == u.values);
    }
    std::filesystem::remove(path);
    CHECK_THROWS_AS(io::serialize_npy({"F32", {2}, {1, 2, 3}}), r4d::Error);
}

TEST_CASE("npy header versions 2 and 3, byte order and Fortran order") {
    const std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }";
    for (int major : {2, 3}) CHECK(parse_npy(npy(major, dict, raw<float>({1.5f, -2}))).values == std::vector<float>{1.5f, -2});
    float big;
    const std::uint32_t bits = 0x0000c03f;  // 1.5f in big-endian byte order
    std::memcpy(&big, &bits, 4);
    CHECK(parse_npy(npy(1, "{'descr': '>f4', 'fortran_order': False, 'shape': (1,)}", raw<float>({big}))).values[0] ==
          1.5f);
    const auto f = parse_npy(npy(1, "{\"shape\": (2, 3), \"fortran_order\": True, \"descr\": \"<i4\"}",
                                 raw<std::int32_t>({0, 3, 1, 4, 2, 5})));
    CHECK(f.values == arange(6, 1.0f, 0.0f));
    // An empty Fortran-order array whose other extents overflow any stride (found by fuzz_npy):
    // empty, with its shape, and no overflow (the sanitizer build checks).
    const auto empty = parse_npy(npy(1, "{'descr': '>f8', 'fortran_order': True, 'shape': (0, 3000000000000, 800000004), }", ""));
    CHECK(empty.values.empty());
    CHECK(empty.shape == std::vector<std::int64_t>{0, 3000000000000, 800000004});
}

TEST_CASE("npy rejects bad files") {
    const std::string data = raw<float>({1, 2});
    const std::string good = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }";
    CHECK_THROWS_WITH_AS(parse_npy(std::string("\x93NUMPX\x01\x00\x10\x00", 10), "a.npy"), doctest::Contains("a.npy: not a .npy file"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(4, good, data)), doctest::Contains("unsupported .npy version 4"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, "{'descr': '|O', 'fortran_order': False, 'shape': (2,), }", data)),
                         doctest::Contains("object arrays"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (2,)}", data)),
                         doctest::Contains("structured dtype"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, "{'descr': '<f4', 'shape': (2,), }", data)),
                         doctest::Contains("must have 'descr', 'fortran_order' and 'shape'"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'x': 1}", data)),
                         doctest::Contains("unexpected key 'x'"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, "{'descr': '<f4', 'fortran_order': Maybe, 'shape': (2,)}", data)),
                         doctest::Contains("bad header dict"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2.5,)}", data)),
                         doctest::Contains("bad header dict"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, "{'descr': '<c8', 'fortran_order': False, 'shape': (2,)}", data)),
                         doctest::Contains("unsupported descr '<c8'"), r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, good, data.substr(0, 6))), doctest::Contains("needs 2 x 4 data bytes, file has 6"),
                         r4d::Error);
    CHECK_THROWS_WITH_AS(parse_npy(npy(1, good, data + "xx")), doctest::Contains("file has 10"), r4d::Error);
    std::string truncated = npy(1, good, data);
    truncated.resize(20);
    CHECK_THROWS_WITH_AS(parse_npy(truncated), doctest::Contains("runs past the end"), r4d::Error);
}

TEST_CASE("npz archives: stored and deflated entries, corruption detected") {
    const auto stored = io::read_npz(fixture("numpy_stored.npz"));
    REQUIRE(stored.size() == 3);
    CHECK(stored.at("weight").values == arange(12, 0.5f, -1.0f));
    CHECK(stored.at("bias").values == arange(4, 1.0f, 0.0f));
    CHECK(stored.at("count").values == std::vector<float>{7});
    const auto deflated = io::read_npz(fixture("numpy_deflated.npz"));
    REQUIRE(deflated.size() == 2);
    CHECK(deflated.at("weight").values == arange(12, 0.5f, -1.0f));
    CHECK(deflated.at("fortran").values == arange(24, 1.0f / 8, 0.0f));

    std::string bytes = io::read_file(fixture("numpy_stored.npz"));
    const std::size_t at = bytes.find("\x93NUMPY") + 140;  // inside the first array's data
    bytes[at] = char(bytes[at] ^ 0x40);
    CHECK_THROWS_WITH_AS(io::parse_npz(bytes, "c.npz"), doctest::Contains("CRC-32 mismatch"), r4d::Error);
    // A deflated entry whose directory claims 2 GB (found by fuzzing: it was allocated up front).
    std::string bomb = io::read_file(fixture("numpy_deflated.npz"));
    const std::uint32_t claimed = 0x7fffffff;
    std::memcpy(&bomb[bomb.find("PK\x01\x02") + 24], &claimed, 4);
    CHECK_THROWS_WITH_AS(io::parse_npz(bomb, "b.npz"), doctest::Contains("is impossible for"), r4d::Error);
    CHECK_THROWS_WITH_AS(io::parse_npz(std::string(100, 'x'), "d.npz"), doctest::Contains("not a zip archive"),
                         r4d::Error);
}

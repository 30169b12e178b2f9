#include <doctest/doctest.h>

#include <r4d/cnn/conv2d.hpp>
#include <r4d/io/weights.hpp>

#include <filesystem>
#include <limits>

#include "../test_util.hpp"

using namespace r4d;

namespace {

// A small component following the visitor contract: a Linear [out, in] and a frozen buffer.
struct Toy {
    nn::Parameter weight{3, 4};
    nn::Parameter bias{std::vector<std::int64_t>{4}, 1, 4};
    nn::Parameter stat{std::vector<std::int64_t>{2}, 1, 2, true};

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(nn::join(prefix, "lin.weight"), weight);
        f(nn::join(prefix, "lin.bias"), bias);
        f(nn::join(prefix, "bn.running_mean"), stat);
    }
};

// Two parameters named as numpy_stored.npz's arrays.
struct Pair {
    nn::Parameter weight{3, 4};
    nn::Parameter bias{std::vector<std::int64_t>{4}, 1, 4};
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(nn::join(prefix, "weight"), weight);
        f(nn::join(prefix, "bias"), bias);
    }
};

void fill(Toy& t, float start) {
    t.visit_parameters([&](const std::string&, nn::Parameter& p) {
        for (Eigen::Index i = 0; i < p.value.size(); ++i) p.value.data()[i] = start + float(i);
        start += 100;
    });
}

io::TensorMap toy_tensors(float start = 0) {
    Toy t;
    fill(t, start);
    return io::collect_weights(t).tensors;
}

}  // namespace

TEST_CASE("save_weights and load_weights round-trip every parameter by name") {
    Toy a;
    fill(a, 1.5f);
    const auto path = std::filesystem::temp_directory_path() / "r4d_test_weights.safetensors";
    io::save_weights(a, path, {{"model", "toy"}});
    const auto file = io::read_safetensors(path);
    CHECK(file.metadata.at("model") == "toy");
    CHECK(file.metadata.at("r4d.format") == "1");
    CHECK(file.tensors.at("lin.weight").shape == std::vector<std::int64_t>{3, 4});
    CHECK(file.tensors.at("lin.bias").shape == std::vector<std::int64_t>{4});

    Toy b;
    io::load_weights(b, path);
    CHECK(b.weight.value == a.weight.value);
    CHECK(b.bias.value == a.bias.value);
    CHECK(b.stat.value == a.stat.value);
    CHECK(b.weight.value(1, 0) == 1.5f + 4);  // row-major [out, in], PyTorch's order
    std::filesystem::remove(path);
}

TEST_CASE("load_weights reports missing, unexpected and mismatched tensors together") {
    auto tensors = toy_tensors();
    tensors.erase("lin.bias");
    tensors["extra.weight"] = {"F32", {1}, {0}};
    tensors["lin.weight"].shape = {4, 3};
    tensors["bn.running_mean"].dtype = "I64";
    Toy t;
    fill(t, 7);
    const Matrix before = t.weight.value;
    try {
        io::load_weights(t, tensors, {}, "toy.safetensors");
        FAIL("load_weights accepted a file that does not fit");
    } catch (const r4d::Error& e) {
        const std::string m = e.what();
        CHECK(m.starts_with("toy.safetensors: "));
        CHECK(m.find("1 missing, 1 unexpected, 2 mismatched") != std::string::npos);
        CHECK(m.find("missing: lin.bias [4]") != std::string::npos);
        CHECK(m.find("unexpected: extra.weight [1]") != std::string::npos);
        CHECK(m.find("lin.weight: file has shape [4, 3], model needs [3, 4]") != std::string::npos);
        CHECK(m.find("bn.running_mean: dtype I64 is not a floating type") != std::string::npos);
    }
    CHECK(t.weight.value == before);  // all-or-nothing: nothing was assigned
}

TEST_CASE("load_weights options: ignored extras, prefixes, non-finite values") {
    auto tensors = toy_tensors(3);
    tensors["fc.weight"] = {"F32", {2, 2}, {1, 2, 3, 4}};
    tensors["bn.num_batches_tracked"] = {"I64", {}, {0}};
    Toy t;
    CHECK_THROWS_WITH_AS(io::load_weights(t, tensors), doctest::Contains("2 unexpected"), r4d::Error);
    io::LoadOptions opt;
    opt.ignore = io::torchvision_extras();
    io::load_weights(t, tensors, opt);
    CHECK(t.bias.value(0, 0) == 103.0f);

    io::TensorMap prefixed;
    for (const auto& [name, v] : toy_tensors(9)) prefixed["backbone." + name] = v;
    io::LoadOptions sub;
    sub.prefix = "backbone";
    io::load_weights(t, prefixed, sub);
    CHECK(t.weight.value(0, 0) == 9.0f);

    auto bad = toy_tensors();
    bad["lin.bias"].values[2] = std::numeric_limits<float>::quiet_NaN();
    CHECK_THROWS_WITH_AS(io::load_weights(t, bad), doctest::Contains("lin.bias: non-finite value"), r4d::Error);
    CHECK_THROWS_WITH_AS(io::load_weights(t, std::filesystem::path("w.pt")),
                         doctest::Contains("unknown weight file type"), r4d::Error);
}

TEST_CASE("load_weights reads .npz archives written by numpy") {
    Pair p;
    io::LoadOptions opt;
    opt.ignore = io::names_matching({"count"});
    io::load_weights(p, test::source_dir() / "tests/fixtures/roi/numpy_stored.npz", opt);
    CHECK(p.weight.value(2, 3) == 4.5f);  // arange(12) * 0.5 - 1, row-major
    CHECK(p.bias.value(0, 3) == 3.0f);
}

TEST_CASE("Conv2d weights bind in PyTorch's [out, in, kh, kw] order") {
    cnn::Conv2d conv(2, 3, 3, {.bias = true});
    io::TensorMap tensors;
    std::vector<float> w(3 * 2 * 3 * 3);
    for (std::size_t i = 0; i < w.size(); ++i) w[i] = float(i);
    tensors["conv.weight"] = {"F32", {3, 2, 3, 3}, w};
    tensors["conv.bias"] = {"F32", {3}, {1, 2, 3}};
    io::LoadOptions opt;
    opt.prefix = "conv";
    io::load_weights(conv, tensors, opt);
    CHECK(conv.weight.value(1, 0) == 18.0f);  // out 1, in 0, ky 0, kx 0
    CHECK(conv.bias.value(0, 2) == 3.0f);
    tensors["conv.weight"].shape = {3, 2, 1, 9};
    CHECK_THROWS_WITH_AS(io::load_weights(conv, tensors, opt),
                         doctest::Contains("conv.weight: file has shape [3, 2, 1, 9], model needs [3, 2, 3, 3]"),
                         r4d::Error);
}

// PNG reading and writing: exact 8-bit round trip, deterministic bytes, gray/RGBA inputs, and
// errors that name the file.
#include <doctest/doctest.h>

#include <r4d/io/png.hpp>

#include <png.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/temp_dir.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using r4d::Image;

namespace {

std::string bytes_of(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream os;
    os << in.rdbuf();
    return os.str();
}

// An image whose every value is a distinct multiple of 1/255.
Image levels(std::size_t h, std::size_t w) {
    Image image = Image::from_shape({h, w, 3});
    for (std::size_t i = 0; i < image.size(); ++i) image.data()[i] = static_cast<float>((i * 37) % 256) / 255.0f;
    return image;
}

// Writes raw 8-bit pixels of the given libpng format with libpng itself.
void write_raw(const fs::path& path, png_uint_32 format, int w, int h, const std::vector<unsigned char>& pixels) {
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    png.width = w;
    png.height = h;
    png.format = format;
    REQUIRE(png_image_write_to_file(&png, path.c_str(), 0, pixels.data(), 0, nullptr) != 0);
}

std::string error_of(const fs::path& path) {
    try {
        r4d::io::read_png(path);
    } catch (const r4d::Error& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("PNG round trip is exact at 8 bits and deterministic") {
    r4d::test::TempDir dir;
    const Image image = levels(5, 7);
    r4d::io::write_png(dir / "a.png", image);
    r4d::io::write_png(dir / "sub/b.png", image);
    const Image back = r4d::io::read_png(dir / "a.png");
    REQUIRE(back.shape()[0] == 5);
    REQUIRE(back.shape()[1] == 7);
    REQUIRE(back.shape()[2] == 3);
    CHECK(back == image);
    CHECK(bytes_of(dir / "a.png") == bytes_of(dir / "sub/b.png"));
    CHECK_FALSE(fs::exists(dir / "a.png.tmp"));

    // Values between levels round to the nearest one.
    Image mid = Image::from_shape({1, 1, 3});
    mid(0, 0, 0) = 0.5f;      // 127.5 -> 128
    mid(0, 0, 1) = 0.1f;      // 25.5 -> 26
    mid(0, 0, 2) = 0.0019f;   // 0.48 -> 0
    r4d::io::write_png(dir / "mid.png", mid);
    const Image m = r4d::io::read_png(dir / "mid.png");
    CHECK(m(0, 0, 0) == 128.0f / 255.0f);
    CHECK(m(0, 0, 1) == 26.0f / 255.0f);
    CHECK(m(0, 0, 2) == 0.0f);
}

TEST_CASE("gray and RGBA PNGs read as RGB") {
    r4d::test::TempDir dir;
    write_raw(dir / "gray.png", PNG_FORMAT_GRAY, 2, 1, {0, 200});
    const Image gray = r4d::io::read_png(dir / "gray.png");
    REQUIRE(gray.shape()[2] == 3);
    for (std::size_t c = 0; c < 3; ++c) {
        CHECK(gray(0, 0, c) == 0.0f);
        CHECK(gray(0, 1, c) == 200.0f / 255.0f);
    }
    write_raw(dir / "rgba.png", PNG_FORMAT_RGBA, 1, 1, {10, 20, 30, 128});
    const Image rgba = r4d::io::read_png(dir / "rgba.png");
    CHECK(rgba(0, 0, 0) == 10.0f / 255.0f);  // alpha dropped, colour kept
    CHECK(rgba(0, 0, 1) == 20.0f / 255.0f);
    CHECK(rgba(0, 0, 2) == 30.0f / 255.0f);
}

TEST_CASE("the shared KITTI image reads at its size") {
    const fs::path path = r4d::test::kitti_dir() / "image_2/000000.png";
    if (!fs::is_regular_file(path)) {
        MESSAGE("skipped: no KITTI image at " << path);
        return;
    }
    const Image image = r4d::io::read_png(path);
    CHECK(image.shape()[0] == 370);
    CHECK(image.shape()[1] == 1224);
    CHECK(image.shape()[2] == 3);
}

TEST_CASE("PNG errors name the file") {
    r4d::test::TempDir dir;
    CHECK(error_of(dir / "missing.png").find("missing.png: PNG file not found") != std::string::npos);
    std::ofstream(dir / "text.png") << "not a png at all";
    CHECK(error_of(dir / "text.png").find("text.png: not a readable PNG") != std::string::npos);
    // A truncated PNG: the header reads, the pixels do not.
    r4d::io::write_png(dir / "full.png", levels(64, 64));
    const std::string full = bytes_of(dir / "full.png");
    std::ofstream(dir / "cut.png", std::ios::binary) << full.substr(0, full.size() / 2);
    CHECK(error_of(dir / "cut.png").find("cut.png: corrupt PNG") != std::string::npos);

    const auto write_error = [&](const Image& image) {
        try {
            r4d::io::write_png(dir / "out.png", image);
        } catch (const r4d::Error& e) {
            return std::string(e.what());
        }
        return std::string();
    };
    CHECK(write_error(Image::from_shape({2, 2, 1})).find("out.png: write_png needs an {H, W, 3} image, got {2, 2, 1}") !=
          std::string::npos);
    Image bad = levels(2, 2);
    bad(1, 0, 2) = 1.5f;
    CHECK(write_error(bad).find("pixel value 1.5 at flat index 8 is outside [0, 1]") != std::string::npos);
    bad(1, 0, 2) = std::numeric_limits<float>::quiet_NaN();
    CHECK(write_error(bad).find("outside [0, 1]") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "out.png"));
}

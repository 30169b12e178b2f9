#pragma once
// PNG images through libpng's simplified API. Reading accepts 8-bit gray, gray+alpha, RGB, RGBA
// and palette files and gives an r4d::Image {H, W, 3} in [0, 1] (alpha is dropped, as PIL's
// convert("RGB") does). Writing stores 8-bit RGB; the bytes depend only on the pixels (libpng
// writes no time stamp), and the file appears atomically.
#include <png.h>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/io/atomic_file.hpp"
#include "r4d/io/file.hpp"

namespace r4d::io {

// A PNG's header may claim any size (a 73-byte file can claim 30000 x 30000, a small bomb
// inflates to gigabytes): larger images are refused from the header, before any pixel is
// allocated or inflated. The limits are far above any camera's (KITTI: 1242 x 375).
inline constexpr std::size_t max_png_side = 16384;
inline constexpr std::size_t max_png_pixels = std::size_t{1} << 26;  // 67 M pixels, e.g. 8192 x 8192

struct ImageSize {
    std::size_t width = 0, height = 0;
};

namespace detail {

inline void check_png_size(png_image& png, const std::string& where) {
    const std::size_t w = png.width, h = png.height;
    if (w == 0 || h == 0 || w > max_png_side || h > max_png_side || w * h > max_png_pixels) {
        png_image_free(&png);
        throw Error(where, "PNG of " + std::to_string(w) + " x " + std::to_string(h) +
                               " pixels refused: the limit is " + std::to_string(max_png_side) + " per side and " +
                               std::to_string(max_png_pixels) + " pixels");
    }
}

// Decodes a PNG file with libpng's simplified API into pixels of `format` (a PNG_FORMAT_*);
// `accept(file_format)` first sees the file's own format and returns why it is refused (null:
// accepted). width and height are set.
template <class Pixel, class Accept>
std::vector<Pixel> decode_png(const std::filesystem::path& path, std::string_view what, png_uint_32 format,
                              Accept&& accept, std::size_t& width, std::size_t& height) {
    const std::string where = path.string();
    const std::string file = read_file(path, what);
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    require(png_image_begin_read_from_memory(&png, file.data(), file.size()) != 0, where, "not a readable PNG: ",
            png.message);
    check_png_size(png, where);
    if (const char* refused = accept(png.format)) {
        png_image_free(&png);
        throw Error(where, refused);
    }
    png.format = format;
    width = png.width, height = png.height;
    std::vector<Pixel> pixels(PNG_IMAGE_SIZE(png) / sizeof(Pixel));
    require(png_image_finish_read(&png, nullptr, pixels.data(), 0, nullptr) != 0, where, "corrupt PNG: ", png.message);
    return pixels;
}

// Encodes width x height pixels of `format` once, into a buffer of libpng's worst-case size
// (asking for the size first would compress twice), and writes the file atomically.
inline void encode_png(const std::filesystem::path& path, std::size_t width, std::size_t height, png_uint_32 format,
                       bool fast, const void* pixels) {
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    png.width = static_cast<png_uint_32>(width);
    png.height = static_cast<png_uint_32>(height);
    png.format = format;
    if (fast) png.flags |= PNG_IMAGE_FLAG_FAST;
    png_alloc_size_t size = PNG_IMAGE_PNG_SIZE_MAX(png);
    std::vector<unsigned char> bytes(size);
    require(png_image_write_to_memory(&png, bytes.data(), &size, 0, pixels, 0, nullptr) != 0, path.string(),
            "cannot encode PNG: ", png.message);
    write_atomically(path, [&](std::ostream& out) {
        out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(size));
    });
}

}  // namespace detail

// The image's size from its header, without decoding its pixels.
inline ImageSize png_size(const std::filesystem::path& path) {
    const std::string where = path.string();
    const std::string file = read_file(path, "PNG file");
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    require(png_image_begin_read_from_memory(&png, file.data(), file.size()) != 0, where, "not a readable PNG: ",
            png.message);
    detail::check_png_size(png, where);
    const ImageSize size{png.width, png.height};
    png_image_free(&png);
    return size;
}

inline Image read_png(const std::filesystem::path& path) {
    std::size_t width = 0, height = 0;
    const auto rgba = detail::decode_png<unsigned char>(
        path, "PNG file", PNG_FORMAT_RGBA,
        [](png_uint_32 f) { return (f & PNG_FORMAT_FLAG_LINEAR) ? "16-bit PNG is not supported (8 bits per channel expected)" : nullptr; },
        width, height);
    Image image = Image::from_shape({height, width, 3});
    float* out = image.data();
    for (std::size_t p = 0; p < height * width; ++p)
        for (std::size_t c = 0; c < 3; ++c) *out++ = static_cast<float>(rgba[4 * p + c]) / 255.0f;
    return image;
}

struct PngWriteOptions {
    // libpng's fast compression: several times faster to encode, files ~30 % larger (the
    // synthetic world writes thousands of frames); the bytes are deterministic either way.
    bool fast = false;
};

// Writes an {H, W, 3} image with values in [0, 1] as 8-bit RGB (rounded to the nearest level).
inline void write_png(const std::filesystem::path& path, const Image& image, PngWriteOptions options = {}) {
    const std::string where = path.string();
    require(image.shape()[2] == 3, where, "write_png needs an {H, W, 3} image, got {", image.shape()[0], ", ",
            image.shape()[1], ", ", image.shape()[2], "}");
    require(image.shape()[0] > 0 && image.shape()[1] > 0, where, "cannot write an empty image");
    std::vector<unsigned char> rgb(image.size());
    for (std::size_t i = 0; i < image.size(); ++i) {
        const float v = image.data()[i];
        require(std::isfinite(v) && v >= 0.0f && v <= 1.0f, where, "pixel value ", v, " at flat index ", i,
                " is outside [0, 1]");
        rgb[i] = static_cast<unsigned char>(std::lround(v * 255.0f));
    }
    detail::encode_png(path, image.shape()[1], image.shape()[0], PNG_FORMAT_RGB, options.fast, rgb.data());
}

}  // namespace r4d::io

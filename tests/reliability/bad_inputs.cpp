// The bad-input table: each row is an input and the exact error it must give, an r4d::Error
// whose message contains the given phrase. Rows are grouped by reader; a new rule of a reader
// gets a new row here.
#include <doctest/doctest.h>

#include <r4d/estimator.hpp>
#include <r4d/io/kitti.hpp>
#include <r4d/io/png.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

using namespace r4d;
namespace fs = std::filesystem;

namespace {

struct Row {
    const char* input;                 // what is wrong, in words
    std::function<void()> run;         // reads or uses the input
    const char* phrase;                // must appear in the r4d::Error's message
};

void check_table(const std::vector<Row>& rows) {
    for (const Row& row : rows) {
        CAPTURE(row.input);
        CHECK_THROWS_WITH_AS(row.run(), doctest::Contains(row.phrase), r4d::Error);
    }
}

// ---- safetensors ---------------------------------------------------------------------------

std::string le64(std::uint64_t n) {
    std::string s(8, '\0');
    std::memcpy(s.data(), &n, 8);
    return s;
}
std::string safetensors(const std::string& header, std::size_t data_bytes) {
    return le64(header.size()) + header + std::string(data_bytes, '\0');
}
std::function<void()> parse_st(std::string bytes) {
    return [bytes] { io::parse_safetensors(bytes, "w.safetensors"); };
}

// ---- .npy ----------------------------------------------------------------------------------

std::string npy(const std::string& dict, std::size_t data_bytes, char major = 1) {
    std::string s = std::string("\x93NUMPY", 6) + major + '\0';
    const std::uint16_t len = static_cast<std::uint16_t>(dict.size());
    s.append(reinterpret_cast<const char*>(&len), 2);
    return s + dict + std::string(data_bytes, '\0');
}
std::function<void()> parse_npy(std::string bytes) {
    return [bytes] { io::parse_npy(bytes, "a.npy"); };
}

// ---- KITTI ---------------------------------------------------------------------------------

const std::string car = "Car 0.00 0 -1.58 587.01 173.33 614.12 200.12 1.65 1.67 3.64 -0.65 1.71 46.70 -1.59";
std::string with_field(std::size_t index, const std::string& value) {  // index 0-based
    std::vector<std::string> tokens;
    std::size_t start = 0;
    for (std::size_t end; (end = car.find(' ', start)) != std::string::npos; start = end + 1)
        tokens.push_back(car.substr(start, end - start));
    tokens.push_back(car.substr(start));
    tokens.at(index) = value;
    std::string line;
    for (const auto& t : tokens) line += (line.empty() ? "" : " ") + t;
    return line;
}
std::function<void()> parse_labels(std::string text) {
    return [text] { kitti::parse_labels(text, "label_2/000001.txt"); };
}
const std::string p2 = "P2: 721.5 0 609.5 44.8 0 721.5 172.8 0.2 0 0 1 0.0027";
std::function<void()> parse_calib(std::string text) {
    return [text] { kitti::parse_calib(text, "calib/000001.txt"); };
}
std::function<void()> parse_image_set(std::string text) {
    return [text] { kitti::parse_image_set(text, "ImageSets/val.txt"); };
}

// ---- frames --------------------------------------------------------------------------------

using Geo = Estimator<backbone::None, nodes<BoxEmbedding<8>>, edges<SharedReference, GeoDistance<8>>,
                      fusion::Attention<1, 8>, heads<AbsoluteHead, RelativeHead>>;

Frame good_frame() {
    Frame f;
    f.id = "000042";
    f.width = 1242;
    f.height = 375;
    f.targets.push_back({Box2D(600, 170, 640, 200), "Car", 60.0});
    f.references.push_back({Box2D(300, 160, 420, 260), 15.0, ReferenceKind::lidar, 1.0, "Car"});
    return f;
}
std::function<void()> predict(std::function<void(Frame&)> spoil) {
    return [spoil] {
        Frame f = good_frame();
        spoil(f);
        Geo est;
        est.predict(f);
    };
}

// A component with one Linear, for weight binding.
struct Tiny {
    nn::Linear fc{3, 2};
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        fc.visit_parameters(f, nn::join(prefix, "fc"));
    }
};
io::TensorMap tiny_weights() {
    io::TensorMap m;
    m["fc.weight"] = {"F32", {2, 3}, std::vector<float>(6, 0.5f)};
    m["fc.bias"] = {"F32", {2}, {1.0f, 2.0f}};
    return m;
}
std::function<void()> load(std::function<void(io::TensorMap&)> spoil) {
    return [spoil] {
        io::TensorMap m = tiny_weights();
        spoil(m);
        Tiny tiny;
        io::load_weights(tiny, m, {}, "tiny.safetensors");
    };
}

constexpr double not_a_number = std::numeric_limits<double>::quiet_NaN();
constexpr double infinity = std::numeric_limits<double>::infinity();

}  // namespace

TEST_CASE("bad safetensors files") {
    const std::string a8 = R"("a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]})";
    check_table({
        {"file shorter than the size field", parse_st("\x10\0\0\0\0"), "shorter than the 8-byte header size"},
        {"truncated header", parse_st(le64(100) + R"({"a": {"dtype")"), "runs past the end of the file"},
        {"oversized header", parse_st(le64(200'000'000) + "{}"), "exceeds the limit of 100000000 bytes"},
        {"header not JSON", parse_st(safetensors("{nope}", 0)), "header is not valid JSON"},
        {"header not an object", parse_st(safetensors("[1, 2]", 0)), "must be a JSON object starting with '{'"},
        {"overlapping data offsets",
         parse_st(safetensors("{" + a8 + R"(, "b": {"dtype": "F32", "shape": [2], "data_offsets": [4, 12]}})", 12)),
         "overlap tensor 'a' which ends at 8"},
        {"a hole between data offsets",
         parse_st(safetensors("{" + a8 + R"(, "b": {"dtype": "F32", "shape": [2], "data_offsets": [12, 20]}})", 20)),
         "leave a hole: bytes [8, 12)"},
        {"trailing data bytes", parse_st(safetensors("{" + a8 + "}", 12)), "trailing bytes belong to no tensor"},
        {"offsets past the data", parse_st(safetensors("{" + a8 + "}", 4)), "run past the data buffer of 4 bytes"},
        {"unknown dtype", parse_st(safetensors(R"({"a": {"dtype": "Q7", "shape": [2], "data_offsets": [0, 8]}})", 8)),
         "unknown or unsupported dtype 'Q7'"},
        {"shape and data size differ",
         parse_st(safetensors(R"({"a": {"dtype": "F32", "shape": [3], "data_offsets": [0, 8]}})", 8)),
         "shape [3] of F32 needs 3 x 4 bytes but data_offsets [0, 8] hold 8"},
        {"negative shape extent",
         parse_st(safetensors(R"({"a": {"dtype": "F32", "shape": [-2], "data_offsets": [0, 8]}})", 8)),
         "shape extent must be non-negative"},
        {"a tensor named twice", parse_st(safetensors("{" + a8 + ", " + a8 + "}", 8)), "tensor 'a' appears twice"},
    });
}

TEST_CASE("weights that do not fit the model") {
    check_table({
        {"a tensor of the wrong shape", load([](io::TensorMap& m) { m["fc.weight"].shape = {3, 2}; }),
         "fc.weight: file has shape [3, 2], model needs [2, 3]"},
        {"a missing parameter", load([](io::TensorMap& m) { m.erase("fc.bias"); }), "missing: fc.bias [2]"},
        {"an unexpected tensor", load([](io::TensorMap& m) { m["fc.extra"] = {"F32", {1}, {0.0f}}; }),
         "unexpected: fc.extra [1]"},
        {"an integer tensor", load([](io::TensorMap& m) { m["fc.bias"].dtype = "I64"; }), "is not a floating type"},
        {"a NaN weight", load([](io::TensorMap& m) { m["fc.bias"].values[1] = std::nanf(""); }), "non-finite value"},
    });
}

TEST_CASE("bad .npy files") {
    const std::string f4 = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }\n";
    check_table({
        {"bad magic", parse_npy("\x93NUMPZ\x01\0\0\0"), "bad magic"},
        {"unsupported version", parse_npy(npy(f4, 8, 7)), "unsupported .npy version 7.0"},
        {"header longer than the file", parse_npy(npy(f4, 0).substr(0, 30)), "runs past the end of the file"},
        {"bad header dict", parse_npy(npy("{'descr': '<f4', 'fortran_order': Maybe, 'shape': (2,), }", 8)),
         "bad header dict: fortran_order must be True or False"},
        {"header dict without shape", parse_npy(npy("{'descr': '<f4', 'fortran_order': False}", 8)),
         "header dict must have 'descr', 'fortran_order' and 'shape'"},
        {"object dtype", parse_npy(npy("{'descr': '|O', 'fortran_order': False, 'shape': (2,), }", 16)),
         "object arrays (descr '|O') are refused"},
        {"structured dtype", parse_npy(npy("{'descr': [('x', '<f4')], 'fortran_order': False, 'shape': (2,), }", 8)),
         "structured dtype"},
        {"data shorter than the shape", parse_npy(npy(f4, 4)), "needs 2 x 4 data bytes, file has 4"},
        {"data longer than the shape", parse_npy(npy(f4, 12)), "needs 2 x 4 data bytes, file has 12"},
        {"an .npz shorter than a zip directory", [] { io::parse_npz("PK\x05\x06", "w.npz"); }, "not a zip archive (too short)"},
        {"an .npz without a zip directory", [] { io::parse_npz(std::string(64, 'x'), "w.npz"); },
         "not a zip archive (no end of central directory)"},
    });
}

TEST_CASE("bad KITTI label lines") {
    check_table({
        {"too few fields", parse_labels(car.substr(0, car.rfind(' '))), "label_2/000001.txt:1: expected 15 fields (16 with score), got 14"},
        {"too many fields", parse_labels(car + " 0.9 7"), "expected 15 fields (16 with score), got 17"},
        {"a non-number", parse_labels(with_field(4, "58x.01")), "field 5 'bbox_left': not a number: '58x.01'"},
        {"a NaN", parse_labels(with_field(13, "nan")), "field 14 'z': not a finite number: 'nan'"},
        {"an infinity", parse_labels(with_field(11, "-inf")), "field 12 'x': not a finite number: '-inf'"},
        {"a negative size", parse_labels(with_field(8, "-1.5")), "field 9 'h': negative size -1.5"},
        {"an inverted box", parse_labels(with_field(6, "500.00")), "inverted box, bbox_right 500.00 < bbox_left 587.01"},
        {"occlusion not an integer", parse_labels(with_field(2, "1.5")), "field 3 'occluded': not an integer: '1.5'"},
        {"occlusion out of range", parse_labels(with_field(2, "4")), "occlusion must be 0, 1, 2 or 3, got 4"},
        {"truncation out of range", parse_labels(with_field(1, "1.20")), "truncation must lie in [0, 1]"},
        {"an empty line inside", parse_labels(car + "\n\n" + car + "\n"), "label_2/000001.txt:2: empty line"},
        {"a class outside KITTI's", parse_labels(with_field(0, "truck")), "field 1 'type': unknown class 'truck' (expected one of Car, Van, Truck"},
        {"an absurd distance", parse_labels(with_field(13, "1e9")), "field 14 'z': 1e9 m is beyond 1000 m"},
        {"an absurd lateral position", parse_labels(with_field(11, "-2000")), "field 12 'x': -2000 m is beyond 1000 m"},
        {"an absurd size", parse_labels(with_field(10, "364")), "field 11 'l': size 364 m is over 100 m"},
    });
}

TEST_CASE("files that are not regular files, and images too large to allocate") {
    const fs::path dir = fs::temp_directory_path() / ("r4d_bad_files_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir / "a_folder.txt");
    REQUIRE(::mkfifo((dir / "a_fifo.txt").c_str(), 0600) == 0);
    // A valid 1 x 1 PNG whose header then claims width x height (its CRC recomputed): the decoder
    // must refuse it from the header, before allocating or inflating anything.
    const auto png_claiming = [&](std::uint32_t width, std::uint32_t height) {
        const fs::path path = dir / ("claims_" + std::to_string(width) + "x" + std::to_string(height) + ".png");
        io::write_png(path, Image(xt::zeros<float>({std::size_t(1), std::size_t(1), std::size_t(3)})));
        std::string bytes = io::read_file(path);
        const auto be32 = [](std::uint32_t v) {
            return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
        };
        bytes.replace(16, 8, be32(width) + be32(height));  // IHDR data starts at 16
        std::uint32_t crc = 0xffffffffu;                     // CRC-32 of the chunk type and data
        for (std::size_t i = 12; i < 29; ++i) {
            crc ^= static_cast<unsigned char>(bytes[i]);
            for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
        }
        bytes.replace(29, 4, be32(~crc));
        std::ofstream(path, std::ios::binary) << bytes;
        return path;
    };
    const fs::path huge = png_claiming(30000, 30000), wide = png_claiming(20000, 10), bomb = png_claiming(9000, 9000);
    check_table({
        {"a folder as a label file", [&] { kitti::read_labels(dir / "a_folder.txt"); }, "a_folder.txt: is a folder, not a label file"},
        {"a FIFO as a label file (must not block)", [&] { kitti::read_labels(dir / "a_fifo.txt"); }, "a_fifo.txt: is not a regular file (a FIFO, device or socket)"},
        {"a missing calibration file", [&] { kitti::read_calib(dir / "none.txt"); }, "none.txt: calibration file not found"},
        {"a PNG claiming 30000 x 30000", [&] { io::read_png(huge); }, "PNG of 30000 x 30000 pixels refused"},
        {"a PNG claiming 20000 pixels per row", [&] { io::read_png(wide); }, "PNG of 20000 x 10 pixels refused"},
        {"a PNG bomb (81 M pixels)", [&] { io::read_png(bomb); }, "PNG of 9000 x 9000 pixels refused"},
        {"its size alone", [&] { io::png_size(huge); }, "PNG of 30000 x 30000 pixels refused"},
    });
    fs::remove_all(dir);
}

TEST_CASE("bad KITTI calibration and image sets") {
    check_table({
        {"no P2", parse_calib("P0: 1 0 0 0 0 1 0 0 0 0 1 0\n"), "calibration has no P2 line"},
        {"P2 with 11 values", parse_calib(p2.substr(0, p2.rfind(' ')) + "\n"), "'P2' needs 12 values, got 11"},
        {"a non-number", parse_calib("P2: 721.5 0 609.5 44.8 0 721.5 172.8 0.2 0 0 1 x\n"), "'P2' value 12: not a number: 'x'"},
        {"a zero focal length", parse_calib("P2: 0 0 609.5 44.8 0 721.5 172.8 0.2 0 0 1 0\n"), "focal lengths must be positive"},
        {"an unknown key", parse_calib(p2 + "\nP9: 1\n"), "calib/000001.txt:2: unknown calibration key 'P9'"},
        {"a key twice", parse_calib(p2 + "\n" + p2 + "\n"), "duplicate calibration key 'P2'"},
        {"an empty image set", parse_image_set(""), "image set lists no frames"},
        {"a frame id twice", parse_image_set("000001\n000002\n000001\n"), "ImageSets/val.txt:3: duplicate frame id '000001' (first on line 1)"},
        {"a frame id with a space", parse_image_set("000001\n0000 2\n"), "frame id must be one token"},
    });
}

TEST_CASE("bad boxes and frames") {
    check_table({
        {"an inverted box", [] { (void)Box2D(10, 20, 5, 30); }, "inverted box (10, 20, 5, 30)"},
        {"a NaN corner", [] { (void)Box2D(10, not_a_number, 20, 30); }, "box corners must be finite"},
        {"an infinite corner", [] { (void)Box2D(10, 20, infinity, 30); }, "box corners must be finite"},
        {"a zero-area target", predict([](Frame& f) { f.targets[0].box = Box2D(600, 170, 600, 200); }),
         "target 0 has zero area"},
        {"a target outside the image", predict([](Frame& f) { f.targets[0].box = Box2D(1300, 170, 1340, 200); }),
         "target 0 lies outside the 1242 x 375 image"},
        {"a reference outside the image", predict([](Frame& f) { f.references[0].box = Box2D(-50, 10, -1, 20); }),
         "reference 0 lies outside the 1242 x 375 image"},
        {"a NaN reference distance", predict([](Frame& f) { f.references[0].distance = not_a_number; }),
         "reference distance must be finite and positive"},
        {"an infinite reference distance", predict([](Frame& f) { f.references[0].distance = infinity; }),
         "reference distance must be finite and positive"},
        {"a negative reference distance", predict([](Frame& f) { f.references[0].distance = -3; }),
         "reference distance must be finite and positive"},
        {"a confidence above 1", predict([](Frame& f) { f.references[0].confidence = 1.5; }),
         "reference confidence must be in [0, 1]"},
        {"an image of another size", predict([](Frame& f) { f.image = Image(Image::shape_type{370, 1224, 3}); }),
         "image is 1224 x 370 but the frame says 1242 x 375"},
        {"a depth map of another size", predict([](Frame& f) { f.depth = Image(Image::shape_type{375, 1000, 1}); }),
         "depth image size does not match the frame size"},
        {"no image size", predict([](Frame& f) { f.width = 0; }), "image size must be positive, got 0 x 375"},
    });
}

TEST_CASE("an empty frame has a defined, empty result") {
    Geo est;
    Frame f = good_frame();
    f.targets.clear();
    CHECK(est.predict(f).empty());
    f.references.clear();
    CHECK(est.predict(f).empty());
    // The same estimator still answers a normal frame afterwards.
    const auto p = est.predict(good_frame());
    REQUIRE(p.size() == 1);
    CHECK(std::isfinite(p[0].distance));
}

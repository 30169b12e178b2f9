#pragma once
// KITTI object format: label_2 files, calib files, ImageSets and a dataset that iterates a split.
//
// Parsing is strict: every line, field and value is checked, and anything wrong is an r4d::Error
// whose message names the file, the line, the field (name and 1-based index) and the value.
// Nothing is skipped silently. Writing uses KITTI's own number format (two decimals in labels,
// %.12e in calib files) wherever that format keeps the value exactly; a value it would round
// (e.g. from the synthetic world) is written with the shortest digits that read back to the same
// double, so that write -> read is always lossless and KITTI's originals come back byte for byte.
#include "r4d/core/eigen.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/camera.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/object.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/io/atomic_file.hpp"
#include "r4d/io/file.hpp"
#include "r4d/io/png.hpp"

namespace r4d::kitti {

namespace fs = std::filesystem;

namespace detail {

// Splits text into lines at '\n' (a '\r' before it is dropped). The last line may lack its
// newline; a final newline does not start another line.
inline std::vector<std::string_view> split_lines(std::string_view text) {
    std::vector<std::string_view> lines;
    while (!text.empty()) {
        const std::size_t end = text.find('\n');
        std::string_view line = text.substr(0, end);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        lines.push_back(line);
        if (end == std::string_view::npos) break;
        text.remove_prefix(end + 1);
    }
    return lines;
}

inline bool is_blank(char c) { return c == ' ' || c == '\t'; }

// Whitespace-separated tokens of one line.
inline std::vector<std::string_view> split_tokens(std::string_view line) {
    std::vector<std::string_view> tokens;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && is_blank(line[i])) ++i;
        const std::size_t start = i;
        while (i < line.size() && !is_blank(line[i])) ++i;
        if (i > start) tokens.push_back(line.substr(start, i - start));
    }
    return tokens;
}

inline std::string location(std::string_view source, std::size_t line_number) {
    return std::string(source) + ":" + std::to_string(line_number);
}

// Names a field in messages, built only when a message is: "field 9 'h'" or "'P2' value 3".
struct LabelField {
    std::string_view name;
    std::size_t number;  // 1-based, like KITTI's devkit documentation
    friend std::ostream& operator<<(std::ostream& os, const LabelField& f) {
        return os << "field " << f.number << " '" << f.name << "'";
    }
};
struct CalibValue {
    std::string_view key;
    std::size_t number;  // 1-based
    friend std::ostream& operator<<(std::ostream& os, const CalibValue& f) {
        return os << "'" << f.key << "' value " << f.number;
    }
};

// The whole token must be a finite decimal number.
template <class Field>
double parse_double(std::string_view token, std::string_view where, const Field& field) {
    double value = 0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    require(ec == std::errc() && end == token.data() + token.size(), where, field, ": not a number: '", token, "'");
    require(std::isfinite(value), where, field, ": not a finite number: '", token, "'");
    return value;
}

template <class Field>
int parse_int(std::string_view token, std::string_view where, const Field& field) {
    int value = 0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    require(ec == std::errc() && end == token.data() + token.size(), where, field, ": not an integer: '", token, "'");
    return value;
}

// KITTI's printf format when it keeps the value exactly, else the shortest exact digits.
inline std::string format_number(double value, const char* kitti_format, std::chars_format fallback) {
    require(std::isfinite(value), "kitti::format_number", "cannot write non-finite value ", value);
    char buffer[64];
    const int n = std::snprintf(buffer, sizeof buffer, kitti_format, value);
    // snprintf returns the untruncated length: only a complete rendering is read back.
    if (n > 0 && n < static_cast<int>(sizeof buffer)) {
        double back = 0;
        std::from_chars(buffer, buffer + n, back);
        if (back == value) return std::string(buffer, static_cast<std::size_t>(n));
    }
    const auto result = std::to_chars(buffer, buffer + sizeof buffer, value, fallback);
    return std::string(buffer, result.ptr);
}

// Shortest exact digits (KITTI writes DontCare's placeholders as "-1", "-10", "-1000").
inline std::string format_shortest(double value) {
    char buffer[64];
    const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
    return std::string(buffer, result.ptr);
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// label_2 files: one object per line, 15 fields, an optional 16th (score, in detection results).

inline constexpr std::array<std::string_view, 16> label_fields = {
    "type", "truncated", "occluded", "alpha", "bbox_left", "bbox_top", "bbox_right", "bbox_bottom",
    "h", "w", "l", "x", "y", "z", "rotation_y", "score"};

// KITTI's object classes: a label_2 line of another type (a misspelt 'truck') is an error, not
// an object silently left out. Readers of other label-format files (the synthetic world's map/
// landmarks) pass their own list, or none to accept any one-word type.
inline constexpr std::array<std::string_view, 9> object_classes = {
    "Car", "Van", "Truck", "Pedestrian", "Person_sitting", "Cyclist", "Tram", "Misc", "DontCare"};
inline constexpr std::span<const std::string_view> any_class{};

// What a label may hold, in metres: a coordinate beyond max_label_coordinate (KITTI's farthest
// label is at 94 m, the synthetic world's at 250 m) or a size beyond max_label_size is not a
// measurement (a z of 1e9 would reach the metrics as an RMSE of 1e8).
inline constexpr double max_label_coordinate = 1000.0, max_label_size = 100.0;
// A label or detection file of more lines than this is not one camera frame's objects (KITTI's
// training labels have at most 22 lines a file; docs/reliability.md, "Limits"): refused before
// its objects take memory.
inline constexpr std::size_t max_objects_per_file = 10000;

// How the object fields of a line are read: the classes a type may name; a detector's line
// (`detection`: unknown 3D fields allowed, see parse_label_line); how many fields come before
// the type (KITTI tracking's frame and track id), so that messages number fields as the devkit
// does; and whether truncation is KITTI tracking's level (0, 1, 2) instead of a share in [0, 1].
struct LabelSyntax {
    std::span<const std::string_view> classes = object_classes;
    bool detection = false;
    std::size_t leading_fields = 0;
    bool truncation_levels = false;
};

namespace detail {

// The object fields of one line (`tokens`: type .. rotation_y, optional score).
inline Object3D parse_object_fields(std::span<const std::string_view> tokens, std::string_view where,
                                    const LabelSyntax& syntax) {
    const auto field = [&](std::size_t i) { return LabelField{label_fields[i], i + 1 + syntax.leading_fields}; };
    const auto number = [&](std::size_t i) { return parse_double(tokens[i], where, field(i)); };
    const bool detection = syntax.detection;

    Object3D o;
    o.type = std::string(tokens[0]);
    const auto& classes = syntax.classes;
    if (!classes.empty() && std::find(classes.begin(), classes.end(), tokens[0]) == classes.end()) {
        std::string known;
        for (std::string_view c : classes) known += (known.empty() ? "" : ", ") + std::string(c);
        throw Error(std::string(where), r4d::detail::concat(field(0), ": unknown class '", o.type, "' (expected one of ",
                                                            known, ")"));
    }
    const bool dont_care = o.is_dont_care();
    o.truncated = number(1);
    o.occluded = parse_int(tokens[2], where, field(2));
    o.alpha = number(3);
    const double x1 = number(4), y1 = number(5), x2 = number(6), y2 = number(7);
    require(x1 <= x2, where, field(6), ": inverted box, bbox_right ", tokens[6], " < bbox_left ", tokens[4]);
    require(y1 <= y2, where, field(7), ": inverted box, bbox_bottom ", tokens[7], " < bbox_top ", tokens[5]);
    o.box = Box2D(x1, y1, x2, y2, where);
    o.height = number(8);
    o.width = number(9);
    o.length = number(10);
    o.location = Eigen::Vector3d(number(11), number(12), number(13));
    o.rotation_y = number(14);
    if (tokens.size() == 16) o.score = number(15);

    if (!dont_care) {
        if (syntax.truncation_levels)
            require((detection && o.truncated == -1) || o.truncated == 0 || o.truncated == 1 || o.truncated == 2, where,
                    field(1), ": truncation must be the level 0, 1 or 2, got ", tokens[1]);
        else
            require((detection && o.truncated == -1) || (o.truncated >= 0 && o.truncated <= 1), where, field(1),
                    ": truncation must lie in [0, 1], got ", tokens[1]);
        require((detection && o.occluded == -1) || (o.occluded >= 0 && o.occluded <= 3), where, field(2),
                ": occlusion must be 0, 1, 2 or 3, got ", tokens[2]);
        const double sizes[] = {o.height, o.width, o.length};
        for (std::size_t i = 8; i <= 10; ++i) {
            if (detection && sizes[i - 8] == -1) continue;
            require(sizes[i - 8] >= 0, where, field(i), ": negative size ", tokens[i]);
            require(sizes[i - 8] <= max_label_size, where, field(i), ": size ", tokens[i], " m is over ",
                    max_label_size, " m");
        }
        for (std::size_t i = 11; i <= 13; ++i)
            require((detection && o.location[static_cast<Eigen::Index>(i - 11)] == -1000) ||
                        std::abs(o.location[static_cast<Eigen::Index>(i - 11)]) <= max_label_coordinate,
                    where, field(i), ": ", tokens[i], " m is beyond ", max_label_coordinate, " m");
    }
    return o;
}

// The object fields of a line as KITTI writes them, values in its printf format where that keeps
// them exactly, else in the shortest exact digits: label_2 with two decimals and DontCare's
// placeholders without decimals; label_02 (`tracking`) with six decimals throughout and the
// truncation a whole level.
inline std::string format_object_fields(const Object3D& o, bool tracking = false) {
    require(!o.type.empty() && split_tokens(o.type).size() == 1 && o.type.find('\n') == std::string::npos,
            "kitti::format_labels", "object type must be one word, got '", o.type, "'");
    const char* decimals = tracking ? "%.6f" : "%.2f";
    const auto fixed = [&](double v) { return format_number(v, decimals, std::chars_format::general); };
    const auto placeholder = [&](double v) { return o.is_dont_care() && !tracking ? format_shortest(v) : fixed(v); };
    std::string line = o.type;
    const auto add = [&](const std::string& s) { line += ' ', line += s; };
    add(tracking ? format_number(o.truncated, "%.0f", std::chars_format::general) : placeholder(o.truncated));
    add(std::to_string(o.occluded));
    add(placeholder(o.alpha));
    for (double v : {o.box.x1(), o.box.y1(), o.box.x2(), o.box.y2()}) add(fixed(v));
    for (double v : {o.height, o.width, o.length, o.location.x(), o.location.y(), o.location.z(), o.rotation_y})
        add(placeholder(v));
    if (o.score) add(fixed(*o.score));
    return line;
}

}  // namespace detail

// Parses one label line. DontCare lines carry placeholders (-1, -10, -1000) in every field but
// the box, so only the box and number syntax are checked for them.
// A detector's output in the label format (`detection` true) may leave its 3D fields unknown,
// as KITTI's 2D results do: sizes -1, location -1000, rotation and alpha -10, truncation and
// occlusion -1 pass unchecked (and stay as written).
inline Object3D parse_label_line(std::string_view line, std::string_view where,
                                 std::span<const std::string_view> classes = object_classes, bool detection = false) {
    const auto tokens = detail::split_tokens(line);
    require(!tokens.empty(), where, "empty line");
    require(tokens.size() == 15 || tokens.size() == 16, where, "expected 15 fields (16 with score), got ",
            tokens.size(), ": '", line, "'");
    return detail::parse_object_fields(tokens, where, LabelSyntax{classes, detection});
}

// Parses a whole label file's text; `source` names it in errors. An empty text has no objects;
// an empty line anywhere else is an error (a final newline is not an empty line). `detection`: a
// detector's lines (parse_label_line).
inline std::vector<Object3D> parse_labels(std::string_view text, std::string_view source,
                                          std::span<const std::string_view> classes = object_classes,
                                          bool detection = false) {
    std::vector<Object3D> objects;
    const auto lines = detail::split_lines(text);
    require(lines.size() <= max_objects_per_file, source, lines.size(), " lines: over the limit of ",
            max_objects_per_file, " objects per file");
    objects.reserve(lines.size());
    for (std::size_t i = 0; i < lines.size(); ++i)
        objects.push_back(parse_label_line(lines[i], detail::location(source, i + 1), classes, detection));
    return objects;
}

inline std::vector<Object3D> read_labels(const fs::path& path, std::span<const std::string_view> classes = object_classes) {
    return parse_labels(io::read_file(path, "label file"), path.string(), classes);
}

// A detector's boxes in the label format (KITTI's object results: 16 fields with a score, 3D
// fields possibly unknown, see parse_label_line).
inline std::vector<Object3D> read_detections(const fs::path& path) {
    return parse_labels(io::read_file(path, "detection file"), path.string(), object_classes, true);
}

inline std::string format_label_line(const Object3D& o) { return detail::format_object_fields(o); }

inline std::string format_labels(std::span<const Object3D> objects) {
    std::string text;
    for (const Object3D& o : objects) text += format_label_line(o) + '\n';
    return text;
}

inline void write_labels(const fs::path& path, std::span<const Object3D> objects) {
    io::write_text_atomically(path, format_labels(objects));
}

// ---------------------------------------------------------------------------------------------
// calib files: "KEY: v1 ... vn" lines. P2 is always there (r4d's camera); KITTI's full files
// also hold P0, P1, P3, R0_rect, Tr_velo_to_cam and Tr_imu_to_velo, and end with an empty line.
// KITTI tracking's files (calib/<seq>.txt) spell the last three "R_rect", "Tr_velo_cam" and
// "Tr_imu_velo", without a colon; they read into the same fields (and are written object-style).

using Matrix34 = Eigen::Matrix<double, 3, 4, Eigen::RowMajor>;
using Matrix33 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

struct Calibration {
    Camera p2;  // the left colour camera (image_2)
    std::optional<Matrix34> p0, p1, p3;
    std::optional<Matrix33> r0_rect;
    std::optional<Matrix34> tr_velo_to_cam, tr_imu_to_velo;

    bool full() const { return p0 || p1 || p3 || r0_rect || tr_velo_to_cam || tr_imu_to_velo; }
};

inline Calibration parse_calib(std::string_view text, std::string_view source) {
    std::optional<Matrix34> p[4];
    std::optional<Matrix33> r0;
    std::optional<Matrix34> velo, imu;
    const auto lines = detail::split_lines(text);
    // KITTI's full files end with an empty line: empty lines are allowed at the end only.
    std::size_t used = lines.size();
    while (used > 0 && detail::split_tokens(lines[used - 1]).empty()) --used;
    bool seen_p2 = false;
    for (std::size_t i = 0; i < used; ++i) {
        const std::string where = detail::location(source, i + 1);
        const auto tokens = detail::split_tokens(lines[i]);
        require(!tokens.empty(), where, "empty line");
        std::string_view key = tokens[0];
        // KITTI tracking's calib files name three keys without the colon and differently.
        const bool tracking_key = key == "R_rect" || key == "Tr_velo_cam" || key == "Tr_imu_velo";
        require(tracking_key || (key.size() > 1 && key.back() == ':'), where,
                "expected 'KEY:' as the first field, got '", key, "'");
        if (!tracking_key) key.remove_suffix(1);
        double* values = nullptr;
        std::size_t count = 12;
        bool already = false;
        const auto take = [&](auto& slot) {
            already = slot.has_value();
            slot.emplace();
            values = slot->data();
            count = static_cast<std::size_t>(slot->size());
        };
        if (key.size() == 2 && key[0] == 'P' && key[1] >= '0' && key[1] <= '3') take(p[key[1] - '0']);
        else if (key == "R0_rect" || key == "R_rect") take(r0);
        else if (key == "Tr_velo_to_cam" || key == "Tr_velo_cam") take(velo);
        else if (key == "Tr_imu_to_velo" || key == "Tr_imu_velo") take(imu);
        else throw Error(where, r4d::detail::concat("unknown calibration key '", key,
                                               "' (expected P0..P3, R0_rect, Tr_velo_to_cam, Tr_imu_to_velo)"));
        require(!already, where, "duplicate calibration key '", key, "'");
        require(tokens.size() == count + 1, where, "'", key, "' needs ", count, " values, got ", tokens.size() - 1);
        for (std::size_t v = 0; v < count; ++v)
            values[v] = detail::parse_double(tokens[v + 1], where, detail::CalibValue{key, v + 1});
        seen_p2 = seen_p2 || key == "P2";
    }
    require(seen_p2, source, "calibration has no P2 line");
    return Calibration{Camera(*p[2], r4d::detail::concat(source, ": P2")), p[0], p[1], p[3], r0, velo, imu};
}

inline Calibration read_calib(const fs::path& path) {
    return parse_calib(io::read_file(path, "calibration file"), path.string());
}

inline std::string format_calib(const Calibration& c) {
    std::string text;
    const auto line = [&](std::string_view key, const auto& m) {
        text += key;
        text += ':';
        for (Eigen::Index r = 0; r < m.rows(); ++r)
            for (Eigen::Index k = 0; k < m.cols(); ++k)
                text += ' ' + detail::format_number(m(r, k), "%.12e", std::chars_format::scientific);
        text += '\n';
    };
    if (c.p0) line("P0", *c.p0);
    if (c.p1) line("P1", *c.p1);
    line("P2", c.p2.P());
    if (c.p3) line("P3", *c.p3);
    if (c.r0_rect) line("R0_rect", *c.r0_rect);
    if (c.tr_velo_to_cam) line("Tr_velo_to_cam", *c.tr_velo_to_cam);
    if (c.tr_imu_to_velo) line("Tr_imu_to_velo", *c.tr_imu_to_velo);
    if (c.full()) text += '\n';
    return text;
}

inline void write_calib(const fs::path& path, const Calibration& c) { io::write_text_atomically(path, format_calib(c)); }
// A P2-only file, as r4d's camera needs and the synthetic world writes.
inline void write_calib(const fs::path& path, const Camera& p2) {
    Calibration c;
    c.p2 = p2;
    write_calib(path, c);
}

// ---------------------------------------------------------------------------------------------
// ImageSets/*.txt: one frame id per line ("000123"); the last line may lack its newline.

inline bool valid_id(std::string_view id) {
    if (id.empty()) return false;
    for (char c : id)
        if (!((c >= '0' && c <= '9') || (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_' || c == '-'))
            return false;
    return true;
}

inline std::vector<std::string> parse_image_set(std::string_view text, std::string_view source) {
    std::vector<std::string> ids;
    std::unordered_map<std::string_view, std::size_t> first_line;
    const auto lines = detail::split_lines(text);
    ids.reserve(lines.size());
    for (std::size_t i = 0; i < lines.size(); ++i) {
        const std::string where = detail::location(source, i + 1);
        const std::string_view id = lines[i];
        require(!id.empty(), where, "empty line");
        require(valid_id(id), where, "frame id must be one token of letters, digits, '_' or '-', got '", id, "'");
        const auto [it, fresh] = first_line.emplace(id, i + 1);
        require(fresh, where, "duplicate frame id '", id, "' (first on line ", it->second, ")");
        ids.emplace_back(id);
    }
    require(!ids.empty(), source, "image set lists no frames");
    return ids;
}

inline std::vector<std::string> read_image_set(const fs::path& path) {
    return parse_image_set(io::read_file(path, "image set"), path.string());
}

// ---------------------------------------------------------------------------------------------
// Dataset: a KITTI root (label_2/, calib/, optional image_2/, ImageSets/) and one split of it.
// Frames are read when the iterator is dereferenced, one at a time.

// KITTI's usual image size (most of its frames; some are 1224 x 370 to 1241 x 376): the size of a
// frame whose root has no image, where labels and calibration carry none.
inline constexpr io::ImageSize default_image_size{1242, 375};

struct FrameRecord {
    std::string id;
    std::vector<Object3D> labels;
    Calibration calib;
    std::optional<fs::path> image_path;  // image_2/<id>.png when it exists

    bool has_image() const { return image_path.has_value(); }
    Image load_image() const {
        require(image_path.has_value(), "kitti frame " + id, "has no image in image_2/");
        return io::read_png(*image_path);
    }
    io::ImageSize image_size() const {  // from the PNG header, no pixels decoded
        require(image_path.has_value(), "kitti frame " + id, "has no image in image_2/");
        return io::png_size(*image_path);
    }
};

class Dataset {
public:
    // `split` is a name ("train" -> root/ImageSets/train.txt) or, when it contains a '/' or ends
    // in ".txt", the path of an image-set file.
    Dataset(fs::path root, std::string_view split) : root_(std::move(root)) {
        require(!split.empty(), root_.string(), "empty split name");
        require(fs::is_directory(root_), root_.string(), "KITTI root is not a folder");
        for (const char* sub : {"label_2", "calib"})
            require(fs::is_directory(root_ / sub), (root_ / sub).string(), "KITTI root lacks its ", sub, "/ folder");
        const fs::path given(split);
        const bool is_path = split.find('/') != std::string_view::npos || given.extension() == ".txt";
        split_file_ = is_path ? given : root_ / "ImageSets" / (std::string(split) + ".txt");
        require(fs::is_regular_file(split_file_), split_file_.string(), "split '", split, "' not found (",
                is_path ? "no such file" : "no such file in ImageSets/", ")");
        ids_ = read_image_set(split_file_);
    }

    const fs::path& root() const { return root_; }
    const fs::path& split_file() const { return split_file_; }
    const std::vector<std::string>& ids() const { return ids_; }
    std::size_t size() const { return ids_.size(); }

    fs::path label_path(std::string_view id) const { return root_ / "label_2" / (std::string(id) + ".txt"); }
    fs::path calib_path(std::string_view id) const { return root_ / "calib" / (std::string(id) + ".txt"); }
    fs::path image_path(std::string_view id) const { return root_ / "image_2" / (std::string(id) + ".png"); }

    FrameRecord frame(std::size_t index) const {
        require(index < ids_.size(), split_file_.string(), "frame index ", index, " out of range (", ids_.size(),
                " frames)");
        const std::string& id = ids_[index];
        FrameRecord r{id, read_labels(label_path(id)), read_calib(calib_path(id)), std::nullopt};
        if (fs::path image = image_path(id); fs::is_regular_file(image)) r.image_path = std::move(image);
        return r;
    }

    class iterator {
    public:
        using value_type = FrameRecord;
        using difference_type = std::ptrdiff_t;
        using iterator_category = std::input_iterator_tag;

        iterator() = default;
        iterator(const Dataset* dataset, std::size_t index) : dataset_(dataset), index_(index) {}
        FrameRecord operator*() const { return dataset_->frame(index_); }
        iterator& operator++() { return ++index_, *this; }
        iterator operator++(int) { iterator old = *this; ++index_; return old; }
        friend bool operator==(const iterator&, const iterator&) = default;

    private:
        const Dataset* dataset_ = nullptr;
        std::size_t index_ = 0;
    };

    iterator begin() const { return {this, 0}; }
    iterator end() const { return {this, ids_.size()}; }

private:
    fs::path root_;
    fs::path split_file_;
    std::vector<std::string> ids_;
};

}  // namespace r4d::kitti

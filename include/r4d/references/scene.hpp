#pragma once
// What reference sources read, and the contract they meet.
//
// SceneRecord is one frame's raw sensor view: the camera, the image size and whatever the sensors
// reported (3D detections, radar returns, map landmarks, and under `extra` any data of a user's
// own sensor, by name). It is plain data, filled from KITTI labels, the synthetic world's
// sidecars or a user's own logs (data::FrameOptions::read_scene); a source reads only its own part.
#include "r4d/core/eigen.hpp"

#include <any>
#include <cmath>
#include <map>
#include <concepts>
#include <optional>
#include <ranges>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/camera.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/frame.hpp"
#include "r4d/core/object.hpp"
#include "r4d/core/random.hpp"
#include "r4d/model/concepts.hpp"

namespace r4d {

// One radar return: range and azimuth in the camera's horizontal plane (azimuth positive to the
// right, so the return lies at x = range sin(azimuth), z = range cos(azimuth)); no height.
struct RadarMeasurement {
    double range = 0;          // metres
    double azimuth = 0;        // radians
    double range_sigma = 0;    // the sensor's 1-sigma range noise, metres
    double azimuth_sigma = 0;  // 1-sigma, radians
    double rcs = 0;            // radar cross-section, dBsm
    std::optional<Box2D> box;  // image box from radar-camera association, when one was made
};

// One earlier observation of a track (references::TrackHistory reads them): its image box and
// distance then, its class and confidence, and what a past reference carries (track, age, the
// ego's advance since, measured or estimated, spread).
struct TrackObservation {
    Box2D box;
    double distance = 0;
    std::string type{};
    double confidence = 1.0;
    PastObservation past{};
};

struct SceneRecord {
    std::string id;
    Camera camera;                         // P2: pixels from camera coordinates
    int width = 0, height = 0;             // image size, pixels
    std::vector<Object3D> detections;      // LiDAR 3D detections (or labels), camera frame
    std::vector<RadarMeasurement> radar;
    std::vector<Object3D> landmarks;       // map landmarks, known 3D boxes (all sizes 0: a point)
    std::vector<TrackObservation> history; // earlier observations of the tracks seen now
    std::map<std::string, std::any, std::less<>> extra;  // a custom source's per-frame data, by name

    // The extra data named `name`, as a T; a clear error when it is missing or of another type.
    template <class T>
    const T& extra_as(std::string_view name) const {
        const auto it = extra.find(name);
        require(it != extra.end(), "scene '" + id + "'", "no extra data named '", name, "'");
        const T* value = std::any_cast<T>(&it->second);
        require(value != nullptr, "scene '" + id + "'", "extra data '", name, "' is of another type");
        return *value;
    }
};

// ReferenceSource: turns one scene into references.
//   s.references(const SceneRecord& scene, Rng& rng) const
// returns a range of ReferenceLike values (box, distance, kind, confidence). Each box has positive
// area and lies inside the scene's image, each distance is finite and positive and each confidence
// lies in [0, 1], so that graph::validate accepts the frame. Invalid input (a non-finite number,
// an image without size) is an r4d::Error naming the scene and the item. All randomness (noise,
// dropout) comes from `rng`: the same seed gives the same references. A user's own source needs
// nothing else; see examples/custom_reference.cpp.
template <class S>
using source_reference_t = std::ranges::range_value_t<decltype(std::declval<const S&>().references(
    std::declval<const SceneRecord&>(), std::declval<Rng&>()))>;

template <class S>
concept ReferenceSource = requires(const S& s, const SceneRecord& scene, Rng& rng) {
    { s.references(scene, rng) } -> std::ranges::input_range;
} && ReferenceLike<source_reference_t<S>>;

// A ReferenceLike value as the library's Reference (a Reference keeps its class name).
template <ReferenceLike R>
Reference as_reference(const R& r) {
    if constexpr (std::same_as<R, Reference>) return r;
    else return to_reference(r);
}

// A source's name in errors: its name() when it has one, else its type's name.
template <class S>
std::string source_name(const S& source) {
    if constexpr (requires { std::string(source.name()); }) {
        return std::string(source.name());
    } else {
        const std::string_view f = __PRETTY_FUNCTION__;  // "... [with S = r4d::LidarSource; ...]" (GCC, Clang)
        const std::size_t b = f.find("S = ");
        if (b == std::string_view::npos) return "reference source";
        const std::size_t e = f.find_first_of(";]", b + 4);
        return std::string(f.substr(b + 4, e == std::string_view::npos ? std::string_view::npos : e - b - 4));
    }
}

// Checks one reference a source gave against the contract above (what graph::validate will ask
// of the frame), naming the source, the scene and the reference.
template <class S>
void check_source_reference(const Reference& r, const SceneRecord& scene, std::size_t i, const S& source) {
    const auto where = [&] {  // spelled out only on failure
        return "reference source " + source_name(source) + " (scene '" + scene.id + "') reference " + std::to_string(i);
    };
    const Box2D& b = r.box;
    if (!(std::isfinite(b.x1()) && std::isfinite(b.y1()) && std::isfinite(b.x2()) && std::isfinite(b.y2()) &&
          b.width() > 0 && b.height() > 0))
        throw Error(where(), detail::concat("box (", b.x1(), ", ", b.y1(), ", ", b.x2(), ", ", b.y2(),
                                            ") needs finite corners and a positive area"));
    if (scene.width > 0 && !(b.x2() > 0 && b.y2() > 0 && b.x1() < scene.width && b.y1() < scene.height))
        throw Error(where(), detail::concat("box (", b.x1(), ", ", b.y1(), ", ", b.x2(), ", ", b.y2(),
                                            ") lies outside the ", scene.width, " x ", scene.height, " image"));
    if (!(std::isfinite(r.distance) && r.distance > 0))
        throw Error(where(), detail::concat("distance must be finite and positive, got ", r.distance));
    if (!(std::isfinite(r.confidence) && r.confidence >= 0 && r.confidence <= 1))
        throw Error(where(), detail::concat("confidence must be in [0, 1], got ", r.confidence));
    if (!(static_cast<int>(r.kind) >= 0 && static_cast<int>(r.kind) < max_reference_kinds))
        throw Error(where(), detail::concat("kind ", static_cast<int>(r.kind), " is not a reference kind"));
}

// Every reference a source gives for a scene, as Reference values, in the source's order, each
// checked against the contract: a bad one is an error naming the source, not a surprise at predict.
template <ReferenceSource S>
std::vector<Reference> collect_references(const S& source, const SceneRecord& scene, Rng& rng) {
    std::vector<Reference> out;
    for (const auto& r : source.references(scene, rng)) {
        out.push_back(as_reference(r));
        check_source_reference(out.back(), scene, out.size() - 1, source);
    }
    return out;
}

namespace detail {

inline std::string scene_where(const SceneRecord& s, std::string_view source) {
    return std::string(source) + " (scene '" + s.id + "')";
}

inline void require_image_size(const SceneRecord& s, const std::string& where) {
    require(s.width > 0 && s.height > 0, where, "image size must be positive, got ", s.width, " x ", s.height);
}

// A 3D object as a source reads it: finite location, sizes and rotation, non-negative sizes,
// a score (when present) in [0, 1].
inline void require_valid_object(const Object3D& o, const std::string& where, std::string_view what, std::size_t i) {
    const bool finite = o.location.allFinite() && std::isfinite(o.height) && std::isfinite(o.width) &&
                        std::isfinite(o.length) && std::isfinite(o.rotation_y) && (!o.score || std::isfinite(*o.score));
    require(finite, where, what, " ", i, " ('", o.type, "') has a non-finite location, size, rotation or score");
    require(o.height >= 0 && o.width >= 0 && o.length >= 0, where, what, " ", i, " ('", o.type,
            "') has a negative size (h ", o.height, ", w ", o.width, ", l ", o.length, ")");
    require(!o.score || (*o.score >= 0 && *o.score <= 1), where, what, " ", i, " ('", o.type,
            "') has score ", o.score.value_or(0), " outside [0, 1]");
}

// The part of a box inside the image, or nothing when no area is left (graph::validate's rule).
inline std::optional<Box2D> visible_box(const Box2D& b, int width, int height) {
    const Box2D c = b.clipped(width, height);
    if (c.empty()) return std::nullopt;
    return c;
}

// DontCare is never a reference; an empty class list takes every other class.
inline bool has_class(const std::vector<std::string>& classes, const std::string& type) {
    if (type == "DontCare") return false;
    if (classes.empty()) return true;
    for (const auto& c : classes)
        if (c == type) return true;
    return false;
}

}  // namespace detail

}  // namespace r4d

#pragma once
// Target, Reference and Frame: what an estimator consumes. A target is a box whose distance is
// wanted; a reference is a box whose distance is known (LiDAR, radar, map, ...).
#include <concepts>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/camera.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"

namespace r4d {

// Where a reference's distance came from. The library's sources give lidar, radar and map; a
// user's own sensor gets a kind of its own by name, reference_kind("v2v"), a number from 4 up
// to max_reference_kinds - 1 that is the same for one name throughout the process. The pair
// features' kind one-hot (GeoDistance, GeoRatio) has reference_kind_count slots: every kind from
// `other` up shares the last; ReferenceConfidence (features/geometry.hpp) tells all kinds apart.
enum class ReferenceKind : int { lidar = 0, radar = 1, map = 2, other = 3 };
inline constexpr int reference_kind_count = 4;
inline constexpr int max_reference_kinds = 16;

namespace detail {
struct ReferenceKindNames {
    std::mutex mutex;
    std::vector<std::string> names{"lidar", "radar", "map", "other"};
};
inline ReferenceKindNames& reference_kind_names() {
    static ReferenceKindNames names;
    return names;
}
}  // namespace detail

// The kind named `name`: a built-in one, or a user kind, registered on first use.
inline ReferenceKind reference_kind(std::string_view name) {
    require(!name.empty(), "r4d::reference_kind", "a reference kind needs a name");
    auto& registry = detail::reference_kind_names();
    const std::lock_guard lock(registry.mutex);
    for (std::size_t k = 0; k < registry.names.size(); ++k)
        if (registry.names[k] == name) return static_cast<ReferenceKind>(k);
    require(registry.names.size() < static_cast<std::size_t>(max_reference_kinds), "r4d::reference_kind",
            "cannot add kind '", name, "': all ", max_reference_kinds, " kinds are taken");
    registry.names.emplace_back(name);
    return static_cast<ReferenceKind>(registry.names.size() - 1);
}

// The kinds of this process by number: the built-in four, then the user kinds in the order they
// were first named. A model file records them (Estimator::save), since a kind's number is what a
// model sees.
inline std::vector<std::string> reference_kind_table() {
    auto& registry = detail::reference_kind_names();
    const std::lock_guard lock(registry.mutex);
    return registry.names;
}

// Makes the kinds of a model file's table (`names`, by number) this process's kinds of the same
// numbers, naming the ones it lacks; an error where a name has another number here.
inline void require_reference_kinds(const std::vector<std::string>& names, const std::string& where) {
    for (std::size_t k = 0; k < names.size(); ++k) {
        const int here = static_cast<int>(reference_kind(names[k]));
        require(here == static_cast<int>(k), where, "the model's reference kind '", names[k], "' is kind ", k,
                ", in this process it is kind ", here, " (user kinds are numbered in the order they are first named: "
                "load the model before naming other kinds, or name its kinds first, in its order)");
    }
}

// Whether k is a kind of this process (built-in or registered).
inline bool is_known(ReferenceKind k) {
    auto& registry = detail::reference_kind_names();
    const std::lock_guard lock(registry.mutex);
    const int i = static_cast<int>(k);
    return i >= 0 && static_cast<std::size_t>(i) < registry.names.size();
}

inline std::string to_string(ReferenceKind k) {
    auto& registry = detail::reference_kind_names();
    const std::lock_guard lock(registry.mutex);
    const int i = static_cast<int>(k);
    if (i >= 0 && static_cast<std::size_t>(i) < registry.names.size()) return registry.names[static_cast<std::size_t>(i)];
    return "kind " + std::to_string(i);
}

struct Target {
    Box2D box;
    std::string type{};               // class name when known ("Car"), else empty
    std::optional<double> distance;   // ground truth, metres (training and evaluation only)
    int track = -1;                   // the tracker's id where frames come as a sequence, else -1
};

// What a reference that is an earlier observation of a track carries besides its box (the box
// then) and distance (the distance then): references::TrackHistory makes them.
struct PastObservation {
    int track = -1;           // the track observed
    double age = 0;           // seconds since the observation
    double ego_advance = 0;   // metres by which the ego's motion since has brought it nearer (a
                              // standing object's depth fell by this much)
    bool measured = true;     // measured (LiDAR) or the model's own earlier estimate
    double spread = 0;        // the estimate's spread before calibration, metres (0 when measured)
};

struct Reference {
    Box2D box;
    double distance = 0;              // metres, along the optical axis
    ReferenceKind kind = ReferenceKind::lidar;
    double confidence = 1.0;          // 0..1
    std::string type{};               // class name when known
    std::optional<PastObservation> past{};  // set for an earlier observation of a track
};

// The largest frame r4d takes (graph::validate refuses larger ones before any buffer grows;
// docs/reliability.md, "Limits"): bounds on one batch's memory, far above a camera frame's
// objects (KITTI's training labels hold at most 22 lines a frame). A frame at both limits is, with
// graph::GraphOptions::max_refs = 50, a batch of 50 000 target-reference pairs.
inline constexpr std::size_t max_targets_per_frame = 1000, max_references_per_frame = 10000;

// A frame's image or depth map, shared by the frame's copies: copying a Frame (a training batch's
// copy with jittered boxes, a stream's) copies no pixels. Read-only: replace it whole, and the
// other copies keep theirs. Reads as std::optional<Image> does (bool, has_value, *, ->, reset).
class SharedImage {
public:
    SharedImage() = default;
    SharedImage(std::nullopt_t) {}
    // From an Image or anything an Image is made of (an xtensor expression).
    template <class E>
        requires(!std::same_as<std::remove_cvref_t<E>, SharedImage> && std::constructible_from<Image, E>)
    SharedImage(E&& image) : image_(std::make_shared<const Image>(std::forward<E>(image))) {}

    bool has_value() const { return image_ != nullptr; }
    explicit operator bool() const { return has_value(); }
    const Image& operator*() const { return *image_; }
    const Image* operator->() const { return image_.get(); }
    void reset() { image_.reset(); }

private:
    std::shared_ptr<const Image> image_;
};

struct Frame {
    std::string id;                   // e.g. the KITTI frame id "000123"
    Camera camera;
    int width = 0, height = 0;        // image size in pixels
    SharedImage image;                // {H, W, C} in [0, 1]; absent for geometry-only use
    SharedImage depth;                // {H, W, 1} sparse projected LiDAR depth, metres, 0 = none
    std::vector<Target> targets;
    std::vector<Reference> references;
};

}  // namespace r4d

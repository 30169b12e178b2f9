#pragma once
// Box2D: an axis-aligned image box in pixel corners (x1, y1) top-left, (x2, y2) bottom-right,
// KITTI's convention. A Box2D is always valid: finite corners with x1 <= x2 and y1 <= y2.
// Zero width or height is allowed here (KITTI has such boxes); consumers that need area check it.
#include <algorithm>
#include <cmath>
#include <string_view>

#include "r4d/core/error.hpp"

namespace r4d {

class Box2D {
public:
    Box2D() = default;
    Box2D(double x1, double y1, double x2, double y2, std::string_view where = "Box2D")
        : x1_(x1), y1_(y1), x2_(x2), y2_(y2) {
        require(std::isfinite(x1) && std::isfinite(y1) && std::isfinite(x2) && std::isfinite(y2), where,
                "box corners must be finite, got (", x1, ", ", y1, ", ", x2, ", ", y2, ")");
        require(x1 <= x2 && y1 <= y2, where, "inverted box (", x1, ", ", y1, ", ", x2, ", ", y2,
                "): need x1 <= x2 and y1 <= y2");
    }

    double x1() const { return x1_; }
    double y1() const { return y1_; }
    double x2() const { return x2_; }
    double y2() const { return y2_; }
    double width() const { return x2_ - x1_; }
    double height() const { return y2_ - y1_; }
    double area() const { return width() * height(); }
    double center_x() const { return 0.5 * (x1_ + x2_); }
    double center_y() const { return 0.5 * (y1_ + y2_); }
    bool empty() const { return width() <= 0.0 || height() <= 0.0; }

    // The smallest box holding both (the paper's union box of a target-reference pair).
    Box2D united(const Box2D& o) const {
        return {std::min(x1_, o.x1_), std::min(y1_, o.y1_), std::max(x2_, o.x2_), std::max(y2_, o.y2_)};
    }
    // Overlap area with another box (0 when disjoint).
    double intersection_area(const Box2D& o) const {
        const double w = std::min(x2_, o.x2_) - std::max(x1_, o.x1_);
        const double h = std::min(y2_, o.y2_) - std::max(y1_, o.y1_);
        return (w > 0 && h > 0) ? w * h : 0.0;
    }
    // Clipped to the image [0, width] x [0, height]; a box fully outside collapses onto the border.
    Box2D clipped(double image_width, double image_height) const {
        const auto cx = [&](double v) { return std::clamp(v, 0.0, image_width); };
        const auto cy = [&](double v) { return std::clamp(v, 0.0, image_height); };
        return {cx(x1_), cy(y1_), cx(x2_), cy(y2_)};
    }
    bool inside(double image_width, double image_height) const {
        return x1_ >= 0 && y1_ >= 0 && x2_ <= image_width && y2_ <= image_height;
    }

    friend bool operator==(const Box2D&, const Box2D&) = default;

private:
    double x1_ = 0, y1_ = 0, x2_ = 0, y2_ = 0;
};

// Intersection over union. Identical boxes give 1, even degenerate ones (a label box of zero
// width left untouched is still the label box); two different boxes without area give 0.
inline double iou(const Box2D& a, const Box2D& b) {
    if (a == b) return 1.0;
    const double inter = a.intersection_area(b);
    const double uni = a.area() + b.area() - inter;
    return uni > 0 ? inter / uni : 0.0;
}

}  // namespace r4d

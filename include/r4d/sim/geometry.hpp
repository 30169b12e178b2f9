#pragma once
// Geometry of the synthetic world (box corners: core/object.hpp): projection of a box to its image
// silhouette, convex polygons (hull, clipping to the image, area). Everything here works in
// KITTI's camera frame: x right, y down, z forward along the optical axis.
#include "r4d/core/eigen.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "r4d/core/box.hpp"
#include "r4d/core/camera.hpp"
#include "r4d/core/object.hpp"

namespace r4d::sim {

using Point2 = Eigen::Vector2d;
using Polygon = std::vector<Point2>;

inline double wrap_angle(double a) {
    while (a > std::numbers::pi) a -= 2 * std::numbers::pi;
    while (a < -std::numbers::pi) a += 2 * std::numbers::pi;
    return a;
}

// The smallest depth of a box's corners (the box must be in front of the camera to project).
inline double nearest_depth(const Object3D& o) {
    double z = o.location.z();
    for (const auto& c : box_corners(o)) z = std::min(z, c.z());
    return z;
}

inline double cross(const Point2& o, const Point2& a, const Point2& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

// Convex hull, counter-clockwise in a y-up sense (Andrew's monotone chain); collinear points dropped.
inline Polygon convex_hull(Polygon pts) {
    std::sort(pts.begin(), pts.end(), [](const Point2& a, const Point2& b) {
        return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
    });
    if (pts.size() < 3) return pts;
    Polygon hull(2 * pts.size());
    std::size_t k = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
    }
    for (std::size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
        while (k >= t && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
    }
    hull.resize(k - 1);
    return hull;
}

inline double polygon_area(const Polygon& p) {
    double a = 0;
    for (std::size_t i = 0, n = p.size(); i < n; ++i) {
        const auto& u = p[i];
        const auto& v = p[(i + 1) % n];
        a += u.x() * v.y() - v.x() * u.y();
    }
    return 0.5 * std::abs(a);
}

// Sutherland-Hodgman clipping of a convex polygon to [0, w] x [0, h].
inline Polygon clip_to_rect(Polygon poly, double w, double h) {
    const auto clip = [](const Polygon& in, auto inside, auto intersect) {
        Polygon out;
        for (std::size_t i = 0, n = in.size(); i < n; ++i) {
            const Point2& a = in[i];
            const Point2& b = in[(i + 1) % n];
            const bool ia = inside(a), ib = inside(b);
            if (ia) out.push_back(a);
            if (ia != ib) out.push_back(intersect(a, b));
        }
        return out;
    };
    const auto at_x = [](double x) {
        return [x](const Point2& a, const Point2& b) {
            const double t = (x - a.x()) / (b.x() - a.x());
            return Point2(x, a.y() + t * (b.y() - a.y()));
        };
    };
    const auto at_y = [](double y) {
        return [y](const Point2& a, const Point2& b) {
            const double t = (y - a.y()) / (b.y() - a.y());
            return Point2(a.x() + t * (b.x() - a.x()), y);
        };
    };
    poly = clip(poly, [](const Point2& p) { return p.x() >= 0; }, at_x(0));
    poly = clip(poly, [w](const Point2& p) { return p.x() <= w; }, at_x(w));
    poly = clip(poly, [](const Point2& p) { return p.y() >= 0; }, at_y(0));
    poly = clip(poly, [h](const Point2& p) { return p.y() <= h; }, at_y(h));
    return poly;
}

// Where a box lands in the image: its silhouette (convex hull of the projected corners), the
// unclipped 2D box and the share of the silhouette outside the image (KITTI's truncation).
struct Projection2D {
    Polygon silhouette;
    Box2D box;                // unclipped bounding box of the projected corners
    double truncated = 0;     // 1 - area(silhouette inside image) / area(silhouette)
};

inline Projection2D project_box(const Object3D& o, const Camera& camera, int width, int height) {
    Polygon pts;
    for (const auto& c : box_corners(o)) pts.push_back(camera.project(c));
    Projection2D p;
    double x1 = pts[0].x(), y1 = pts[0].y(), x2 = x1, y2 = y1;
    for (const auto& q : pts) {
        x1 = std::min(x1, q.x()), y1 = std::min(y1, q.y());
        x2 = std::max(x2, q.x()), y2 = std::max(y2, q.y());
    }
    p.box = Box2D(x1, y1, x2, y2, "sim::project_box");
    p.silhouette = convex_hull(std::move(pts));
    const double full = polygon_area(p.silhouette);
    const double inside = polygon_area(clip_to_rect(p.silhouette, width, height));
    p.truncated = full > 0 ? std::clamp(1.0 - inside / full, 0.0, 1.0) : 1.0;
    return p;
}

}  // namespace r4d::sim

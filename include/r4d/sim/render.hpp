#pragma once
// Rendering of a scene with Cairo: sky, verges, road and lane markings as strips of road surface,
// vehicles as shaded boxes with windows and lights, landmarks as boxes; all drawn far to near
// (painter's order) at `supersample` times the image size and box-filtered down, then sensor
// noise. Beside the colour image an ID buffer at the supersampled size records which actor owns
// each sample (0: sky, road, verge); it gives every actor's visible share of its own silhouette,
// hence KITTI's occlusion level, and the LiDAR beams' hits. The ID buffer is filled by a small
// scanline fill of the same silhouettes in the same order (Cairo cannot report per-shape coverage).
#include <cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numeric>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/random.hpp"
#include "r4d/sim/geometry.hpp"
#include "r4d/sim/world.hpp"

namespace r4d::sim {

using Colour = std::array<double, 3>;

struct Palette {
    Colour sky_top, sky_horizon, verge, road, marking;
    double ambient;       // scale of sunlit colours
    double headlights;    // ego headlights' extra light on nearby things (night)
    double fog_distance;  // colours fade to sky_horizon over this distance (metres)
    double noise_sigma;   // sensor noise, in 8-bit grey levels
};

inline Palette palette(Lighting l) {
    switch (l) {
        case Lighting::dawn_dusk:
            return {{0.22, 0.20, 0.42}, {0.96, 0.58, 0.32}, {0.24, 0.22, 0.15}, {0.30, 0.28, 0.29},
                    {0.70, 0.64, 0.58}, 0.55, 0.25, 700, 4.0};
        case Lighting::night:
            return {{0.005, 0.008, 0.025}, {0.05, 0.05, 0.09}, {0.03, 0.03, 0.03}, {0.05, 0.05, 0.055},
                    {0.16, 0.16, 0.15}, 0.10, 0.9, 500, 7.0};
        default:
            return {{0.30, 0.52, 0.86}, {0.78, 0.86, 0.95}, {0.33, 0.44, 0.22}, {0.40, 0.40, 0.42},
                    {0.92, 0.92, 0.90}, 1.0, 0.0, 1100, 2.0};
    }
}

// Per-actor result of rendering: samples of its silhouette inside the image, and those of them
// not covered by anything nearer.
struct Visibility {
    std::int64_t drawn = 0, visible = 0;
    double fraction() const { return drawn > 0 ? double(visible) / double(drawn) : 0.0; }
};

struct Rendering {
    int width = 0, height = 0, supersample = 1;
    std::vector<std::uint8_t> rgb;     // H x W x 3, 8-bit
    std::vector<std::uint16_t> ids;    // (H*ss) x (W*ss): actor index + 1, 0 for the background
    std::vector<Visibility> visibility;  // one per scene actor
    std::uint16_t id_at(double u, double v) const {  // u, v: image pixel coordinates
        const int x = std::clamp(int(u * supersample), 0, width * supersample - 1);
        const int y = std::clamp(int(v * supersample), 0, height * supersample - 1);
        return ids[std::size_t(y) * std::size_t(width * supersample) + std::size_t(x)];
    }
};

class Renderer {
public:
    Rendering render(const Scene& sc, int supersample, Rng& rng) {
        require(sc.width > 0 && sc.height > 0, "sim::Renderer", "empty image size");
        ss_ = supersample;
        sw_ = sc.width * ss_, sh_ = sc.height * ss_;
        if (!surface_ || cairo_image_surface_get_width(surface_.get()) != sw_ ||
            cairo_image_surface_get_height(surface_.get()) != sh_) {
            surface_.reset(cairo_image_surface_create(CAIRO_FORMAT_RGB24, sw_, sh_));
            require(cairo_surface_status(surface_.get()) == CAIRO_STATUS_SUCCESS, "sim::Renderer",
                    "cannot create a ", sw_, "x", sh_, " Cairo surface");
        }
        Rendering out;
        out.width = sc.width, out.height = sc.height, out.supersample = ss_;
        out.ids.assign(std::size_t(sw_) * std::size_t(sh_), 0);
        out.visibility.assign(sc.actors.size(), {});
        ids_ = &out.ids;
        drawn_ = &out.visibility;

        std::unique_ptr<cairo_t, decltype(&cairo_destroy)> cr(cairo_create(surface_.get()), cairo_destroy);
        cr_ = cr.get();
        cairo_scale(cr_, ss_, ss_);
        sc_ = &sc;
        pal_ = palette(sc.lighting);
        draw_sky();
        draw_in_depth_order();
        cairo_surface_flush(surface_.get());
        cr_ = nullptr;

        for (std::uint16_t id : out.ids)
            if (id > 0) ++out.visibility[id - 1].visible;
        out.rgb = downsample_with_noise(sc, rng);
        return out;
    }

private:
    struct SurfaceDeleter {
        void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
    };

    // Terrain strips [s_k, s_k+1] of the road, short near the camera and longer far away.
    static std::vector<double> strip_edges() {
        std::vector<double> s{2.0};
        while (s.back() < 600) s.push_back(s.back() + std::max(1.0, 0.06 * s.back()));
        return s;
    }

    Colour lit(const Colour& c, double light, double depth) const {
        const double fog = 1.0 - std::exp(-depth / pal_.fog_distance);
        Colour out;
        for (int i = 0; i < 3; ++i) out[i] = std::clamp(c[i] * light * (1 - fog) + pal_.sky_horizon[i] * fog, 0.0, 1.0);
        return out;
    }
    double light_at(double depth) const { return pal_.ambient + pal_.headlights * std::exp(-depth / 25.0); }

    bool project(const Eigen::Vector3d& cam, Point2& p) const {
        if (cam.z() < 0.3) return false;
        p = sc_->camera.project(cam);
        return true;
    }
    bool project_world(const std::vector<Eigen::Vector3d>& world, Polygon& poly) const {
        poly.resize(world.size());
        for (std::size_t i = 0; i < world.size(); ++i)
            if (!project(sc_->pose.to_camera(world[i]), poly[i])) return false;
        return true;
    }

    void fill(const Polygon& poly, const Colour& c) {
        if (poly.size() < 3) return;
        cairo_move_to(cr_, poly[0].x(), poly[0].y());
        for (std::size_t i = 1; i < poly.size(); ++i) cairo_line_to(cr_, poly[i].x(), poly[i].y());
        cairo_close_path(cr_);
        cairo_set_source_rgb(cr_, c[0], c[1], c[2]);
        cairo_fill(cr_);
    }

    // Scanline fill of a convex polygon (image pixels) into the ID buffer at sample centres.
    void fill_ids(const Polygon& poly, std::uint16_t id) {
        if (poly.size() < 3) return;
        double ymin = poly[0].y(), ymax = ymin;
        for (const auto& p : poly) ymin = std::min(ymin, p.y()), ymax = std::max(ymax, p.y());
        const int y0 = std::max(0, int(std::ceil(ymin * ss_ - 0.5)));
        const int y1 = std::min(sh_ - 1, int(std::floor(ymax * ss_ - 0.5)));
        auto& ids = *ids_;
        for (int y = y0; y <= y1; ++y) {
            const double yc = (y + 0.5) / ss_;
            double xl = 1e300, xr = -1e300;
            for (std::size_t i = 0, n = poly.size(); i < n; ++i) {
                const Point2& a = poly[i];
                const Point2& b = poly[(i + 1) % n];
                if ((a.y() <= yc) == (b.y() <= yc)) continue;
                const double x = a.x() + (yc - a.y()) / (b.y() - a.y()) * (b.x() - a.x());
                xl = std::min(xl, x), xr = std::max(xr, x);
            }
            if (xl > xr) continue;
            const int x0 = std::max(0, int(std::ceil(xl * ss_ - 0.5)));
            const int x1 = std::min(sw_ - 1, int(std::ceil(xr * ss_ - 0.5)) - 1);
            if (x0 > x1) continue;
            std::fill_n(ids.begin() + std::ptrdiff_t(y) * sw_ + x0, x1 - x0 + 1, id);
            if (id > 0) (*drawn_)[id - 1].drawn += x1 - x0 + 1;
        }
    }

    void draw_sky() {
        const Camera& cam = sc_->camera;
        const double horizon = cam.cy() - cam.fy() * std::tan(sc_->pose.pitch);
        std::unique_ptr<cairo_pattern_t, decltype(&cairo_pattern_destroy)> g(
            cairo_pattern_create_linear(0, std::min(0.0, horizon - 1), 0, horizon), cairo_pattern_destroy);
        cairo_pattern_add_color_stop_rgb(g.get(), 0, pal_.sky_top[0], pal_.sky_top[1], pal_.sky_top[2]);
        cairo_pattern_add_color_stop_rgb(g.get(), 1, pal_.sky_horizon[0], pal_.sky_horizon[1], pal_.sky_horizon[2]);
        cairo_set_source(cr_, g.get());
        cairo_paint(cr_);
        // Land beyond the modelled road, up to the flat horizon.
        const Colour far = lit(pal_.verge, light_at(1e9), 1500);
        cairo_rectangle(cr_, 0, horizon, sc_->width, sc_->height - horizon + 1);
        cairo_set_source_rgb(cr_, far[0], far[1], far[2]);
        cairo_fill(cr_);
    }

    void draw_strip(double a, double b) {
        const Road& r = sc_->road;
        const double depth = sc_->pose.to_camera(r.surface(a, 0)).z();
        const double light = light_at(depth);
        const auto quad = [&](double s0, double s1, double u0, double u1, Polygon& poly) {
            return project_world({r.surface(s0, u0), r.surface(s0, u1), r.surface(s1, u1), r.surface(s1, u0)}, poly);
        };
        Polygon poly;
        if (quad(a, b, -60, 60, poly)) {
            fill(poly, lit(pal_.verge, light, depth));
            fill_ids(convex_hull(poly), 0);
        }
        const double hw = r.half_width();
        if (quad(a, b, -hw - 0.5, hw + 0.5, poly)) fill(poly, lit(pal_.road, light, depth));
        if (a > 300) return;
        const Colour mark = lit(pal_.marking, light, depth);
        const auto line = [&](double u, double width, bool dashed) {
            if (!dashed) {
                if (quad(a, b, u - 0.5 * width, u + 0.5 * width, poly)) fill(poly, mark);
                return;
            }
            for (double d = 12.0 * std::floor(a / 12.0); d < b; d += 12.0) {  // 3 m dashes, 9 m gaps
                const double s0 = std::max(a, d), s1 = std::min(b, d + 3.0);
                if (s0 < s1 && quad(s0, s1, u - 0.5 * width, u + 0.5 * width, poly)) fill(poly, mark);
            }
        };
        line(-hw + 0.2, 0.15, false);
        line(hw - 0.2, 0.15, false);
        for (int k = 1; k < r.lanes; ++k) line(k * r.lane_width - hw, 0.12, k != r.oncoming_lanes);
    }

    // A vertical face of a box: bottom centre c, horizontal half-axis e, height h (up is -y).
    struct Face {
        Eigen::Vector3d c, e;
        double h;
        Eigen::Vector3d at(double u, double t) const { return c + u * e + Eigen::Vector3d(0, -t * h, 0); }
    };

    void face_rect(const Face& f, double u0, double u1, double t0, double t1, const Colour& colour) {
        Polygon poly(4);
        if (project(f.at(u0, t0), poly[0]) && project(f.at(u1, t0), poly[1]) && project(f.at(u1, t1), poly[2]) &&
            project(f.at(u0, t1), poly[3]))
            fill(poly, colour);
    }

    void glow(const Eigen::Vector3d& p, double radius_m, const Colour& c, double strength) {
        Point2 q;
        if (!project(p, q)) return;
        const double r = std::max(0.9, sc_->camera.fx() * radius_m / p.z());
        std::unique_ptr<cairo_pattern_t, decltype(&cairo_pattern_destroy)> g(
            cairo_pattern_create_radial(q.x(), q.y(), 0, q.x(), q.y(), r), cairo_pattern_destroy);
        cairo_pattern_add_color_stop_rgba(g.get(), 0, c[0], c[1], c[2], strength);
        cairo_pattern_add_color_stop_rgba(g.get(), 1, c[0], c[1], c[2], 0);
        cairo_set_operator(cr_, CAIRO_OPERATOR_ADD);
        cairo_set_source(cr_, g.get());
        cairo_arc(cr_, q.x(), q.y(), r, 0, 2 * std::numbers::pi);
        cairo_fill(cr_);
        cairo_set_operator(cr_, CAIRO_OPERATOR_OVER);
    }

    void draw_actor(const Actor& a, std::uint16_t id) {
        const Object3D& o = a.object;
        const auto k = box_corners(o);
        Polygon sil(8);
        for (int i = 0; i < 8; ++i) sil[i] = sc_->camera.project(k[i]);
        fill_ids(convex_hull(sil), id);

        const double depth = o.location.z();
        const double light = light_at(depth);
        const Eigen::Vector3d sun = Eigen::Vector3d(-0.4, -0.8, -0.45).normalized();  // towards the light
        const auto shade = [&](const Eigen::Vector3d& n) {
            const double d = std::max(0.0, n.dot(sun));
            return lit(a.colour, light * (0.45 + 0.55 * d), depth);
        };
        const double c = std::cos(o.rotation_y), s = std::sin(o.rotation_y);
        const Eigen::Vector3d along(c, 0, -s), across(s, 0, c);
        const double hl = 0.5 * o.length, hw = 0.5 * o.width;
        const bool vehicle = a.kind == ActorKind::vehicle;
        const bool truck = o.type == "Truck";
        const Colour glass = lit({0.06, 0.08, 0.11}, light * 1.5, depth);

        // The roof shows when it lies below the camera (y down).
        if (Eigen::Vector3d(0, -1, 0).dot(k[4]) < 0) fill({sil[4], sil[5], sil[6], sil[7]}, shade({0, -1, 0}));
        const std::array<Face, 4> faces{{{o.location + hl * along, hw * across, o.height},
                                         {o.location - hl * along, -hw * across, o.height},
                                         {o.location + hw * across, -hl * along, o.height},
                                         {o.location - hw * across, hl * along, o.height}}};
        const std::array<Eigen::Vector3d, 4> normals{along, -along, across, -across};
        for (int f = 0; f < 4; ++f) {
            const Face& face = faces[f];
            if (normals[f].dot(face.at(0, 0.5)) >= 0) continue;  // facing away from the camera
            face_rect(face, -1, 1, 0, 1, shade(normals[f]));
            if (!vehicle) {
                if (o.type == "Sign") face_rect(face, -0.8, 0.8, 0.45, 0.95, lit({0.92, 0.92, 0.92}, light, depth));
                continue;
            }
            const bool front = f == 0, rear = f == 1;
            if (front || rear) {
                if (!truck || front) face_rect(face, -0.82, 0.82, 0.58, 0.88, glass);
                const Colour lamp = front ? Colour{1.0, 0.96, 0.82} : Colour{0.85, 0.06, 0.04};
                const Colour lamp_colour = a.lights_on ? lamp : lit(lamp, light * 0.7, depth);
                face_rect(face, -0.92, -0.62, 0.32, 0.42, lamp_colour);
                face_rect(face, 0.62, 0.92, 0.32, 0.42, lamp_colour);
            } else if (!truck) {
                face_rect(face, -0.65, 0.55, 0.58, 0.86, glass);
            } else {
                face_rect(face, 0.62, 0.64, 0.05, 0.95, lit({0.15, 0.15, 0.15}, light, depth));  // cab gap
            }
        }
        if (!vehicle || !a.lights_on) return;
        for (int f = 0; f < 2; ++f) {
            if (normals[f].dot(faces[f].at(0, 0.5)) >= 0) continue;
            const bool front = f == 0;
            const Colour c2 = front ? Colour{1.0, 0.93, 0.75} : Colour{1.0, 0.10, 0.05};
            for (double u : {-0.77, 0.77}) glow(faces[f].at(u, 0.37), front ? 0.7 : 0.35, c2, front ? 0.95 : 0.8);
        }
    }

    void draw_in_depth_order() {
        // Far to near: a strip goes before an actor when any of it lies beyond the actor's
        // nearest point, so strips fully in front (a crest) cover it and the road under it does not.
        struct Item { double key; int strip; int actor; };
        std::vector<Item> items;
        const auto edges = strip_edges();
        for (std::size_t k = 0; k + 1 < edges.size(); ++k)
            items.push_back({sc_->pose.to_camera(sc_->road.surface(edges[k + 1], 0)).z(), int(k), -1});
        for (std::size_t i = 0; i < sc_->actors.size(); ++i)
            items.push_back({nearest_depth(sc_->actors[i].object), -1, int(i)});
        std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) { return a.key > b.key; });
        for (const Item& it : items) {
            if (it.strip >= 0)
                draw_strip(edges[it.strip], edges[it.strip + 1]);
            else
                draw_actor(sc_->actors[it.actor], std::uint16_t(it.actor + 1));
        }
    }

    // Box filter to the output size, an exposure jitter and Gaussian-like sensor noise (the sum of
    // four uniforms: cheap, and bit-exact on every platform).
    std::vector<std::uint8_t> downsample_with_noise(const Scene& sc, Rng& rng) const {
        const unsigned char* data = cairo_image_surface_get_data(surface_.get());
        const int stride = cairo_image_surface_get_stride(surface_.get());
        const double gain = rng.uniform(0.92, 1.08) / (255.0 * ss_ * ss_);
        const double sigma = pal_.noise_sigma * std::sqrt(3.0) / 65536.0;
        std::vector<std::uint8_t> rgb(std::size_t(sc.width) * std::size_t(sc.height) * 3);
        std::vector<std::uint32_t> acc(std::size_t(sc.width) * 3);
        for (int y = 0; y < sc.height; ++y) {
            std::fill(acc.begin(), acc.end(), 0u);
            for (int dy = 0; dy < ss_; ++dy) {
                const auto* row = reinterpret_cast<const std::uint32_t*>(data + std::ptrdiff_t(y * ss_ + dy) * stride);
                for (int x = 0; x < sc.width; ++x)
                    for (int dx = 0; dx < ss_; ++dx) {
                        const std::uint32_t p = row[x * ss_ + dx];
                        acc[3 * x] += (p >> 16) & 0xff, acc[3 * x + 1] += (p >> 8) & 0xff, acc[3 * x + 2] += p & 0xff;
                    }
            }
            std::uint8_t* out = rgb.data() + std::size_t(y) * sc.width * 3;
            for (int i = 0; i < sc.width * 3; ++i) {
                const std::uint64_t r = rng();
                const double n = double((r & 0xffff) + ((r >> 16) & 0xffff) + ((r >> 32) & 0xffff) + (r >> 48)) -
                                 2.0 * 65535.0;
                const double v = acc[i] * gain * 255.0 + n * sigma;
                out[i] = std::uint8_t(std::clamp(std::lround(v), 0L, 255L));
            }
        }
        return rgb;
    }

    std::unique_ptr<cairo_surface_t, SurfaceDeleter> surface_;
    cairo_t* cr_ = nullptr;
    const Scene* sc_ = nullptr;
    Palette pal_{};
    int ss_ = 1, sw_ = 0, sh_ = 0;
    std::vector<std::uint16_t>* ids_ = nullptr;
    std::vector<Visibility>* drawn_ = nullptr;
};

}  // namespace r4d::sim

#pragma once
// The pictures of r4d-reproduce and the r4d command: the attention picture (the paper's Figure 8,
// PNG through Cairo), r4d predict --draw's frame picture (PNG), r4d evaluate --out's scatter and
// per-range charts (SVG and PNG), the per-range chart of methods (Figure 5, SVG), the intervals'
// calibration chart (SVG) and tracks over time (SVG). Kept apart from the tools' tables and command
// lines; the Python module draws with it too.
#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <numbers>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <r4d/core/frame.hpp>
#include <r4d/eval/evaluate.hpp>
#include <r4d/eval/intervals.hpp>
#include <r4d/eval/metrics.hpp>
#include <r4d/io/atomic_file.hpp>
#include <r4d/model/head_io.hpp>

namespace figures {

namespace fs = std::filesystem;
using r4d::Box2D;
using r4d::Frame;
using r4d::Target;
using r4d::TargetPrediction;
using r4d::require;
namespace io = r4d::io;

// One target of the attention picture: its frame, the estimator's prediction for it and a caption.
struct AttentionPanel {
    const Frame* frame = nullptr;
    TargetPrediction prediction;
    std::size_t target = 0;  // index into frame->targets
    std::string caption;
};

// The paper's Figure 8, one panel per target, stacked: the target in yellow with its predicted
// and true distance, its highest-weighted reference in red, the others in blue, each reference's
// weight beside it, the caption in the corner.
inline void attention_picture(const std::vector<AttentionPanel>& panels, const fs::path& path) {
    require(!panels.empty(), path.string(), "no target to draw");
    const int scale = panels.front().frame->width <= 640 ? 3 : 1;  // small worlds drawn larger
    const int width = panels.front().frame->width * scale, height = panels.front().frame->height * scale;
    cairo_surface_t* surface =
        cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height * static_cast<int>(panels.size()));
    cairo_t* cr = cairo_create(surface);
    for (std::size_t i = 0; i < panels.size(); ++i) {
        const AttentionPanel& panel = panels[i];
        const Frame& f = *panel.frame;
        require(f.width * scale == width && f.height * scale == height, path.string(),
                "the panels need frames of one size");
        const int y0 = static_cast<int>(i) * height;
        const int stride = cairo_image_surface_get_stride(surface);
        unsigned char* px = cairo_image_surface_get_data(surface);
        cairo_surface_flush(surface);
        for (int y = 0; y < height; ++y)
            for (int x = 0; x < width; ++x) {
                auto* p = reinterpret_cast<std::uint32_t*>(px + (y0 + y) * stride) + x;
                const auto c = [&](int k) {  // a frame without an image (geometry only) is drawn on grey
                    return f.image ? std::uint32_t(std::clamp((*f.image)(y / scale, x / scale, k), 0.0f, 1.0f) * 255)
                                   : std::uint32_t(48);
                };
                *p = (c(0) << 16) | (c(1) << 8) | c(2);
            }
        cairo_surface_mark_dirty(surface);
        const auto rect = [&](const Box2D& b, double r, double g, double bl, double line) {
            cairo_set_source_rgb(cr, r, g, bl);
            cairo_set_line_width(cr, line);
            cairo_rectangle(cr, b.x1() * scale, y0 + b.y1() * scale, b.width() * scale, b.height() * scale);
            cairo_stroke(cr);
        };
        cairo_select_font_face(cr, "sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
        cairo_set_font_size(cr, 11);
        const TargetPrediction& p = panel.prediction;
        std::size_t best = 0;
        for (std::size_t k = 0; k < p.weights.size(); ++k)
            if (p.weights[k] > p.weights[best]) best = k;
        for (std::size_t k = 0; k < p.references.size(); ++k) {
            const Box2D& b = f.references[static_cast<std::size_t>(p.references[k])].box;
            const bool top = k == best;
            rect(b, top ? 1 : 0.2, top ? 0.1 : 0.5, top ? 0.1 : 1, 2);
            char text[32];
            std::snprintf(text, sizeof text, "%.2f", k < p.weights.size() ? p.weights[k] : 0.0);
            cairo_move_to(cr, b.x1() * scale, y0 + b.y1() * scale - 3);
            cairo_show_text(cr, text);
        }
        const Target& target = f.targets[panel.target];
        rect(target.box, 1, 0.9, 0, 2.5);
        char text[64];
        std::snprintf(text, sizeof text, "%.1f m (true %.1f m)", p.distance, target.distance.value_or(0));
        cairo_move_to(cr, target.box.x1() * scale, y0 + target.box.y2() * scale + 13);
        cairo_set_source_rgb(cr, 1, 0.9, 0);
        cairo_show_text(cr, text);
        if (!panel.caption.empty()) {
            cairo_set_font_size(cr, 13);
            cairo_text_extents_t extent;
            cairo_text_extents(cr, panel.caption.c_str(), &extent);
            cairo_set_source_rgb(cr, 0, 0, 0);  // a dark plate: legible on a bright sky
            cairo_rectangle(cr, 4, y0 + 4, extent.x_advance + 8, 19);
            cairo_fill(cr);
            cairo_move_to(cr, 8, y0 + 18);
            cairo_set_source_rgb(cr, 1, 1, 1);
            cairo_show_text(cr, panel.caption.c_str());
        }
    }
    cairo_destroy(cr);
    fs::create_directories(path.parent_path());
    const auto status = cairo_surface_write_to_png(surface, path.string().c_str());
    cairo_surface_destroy(surface);
    require(status == CAIRO_STATUS_SUCCESS, path.string(), "cannot write the attention picture");
}

// One frame's picture (r4d predict --draw): every target in yellow with its number, predicted
// distance (and 90 % interval where the model has a spread) and true distance; every reference
// it used as a line from the target's box to the reference's, coloured by that target's fusion
// weight (blue low, red high), each reference box labelled with its distance; labels placed so
// that none overlaps another; a legend below the image.
inline void frame_picture(const Frame& f, const std::vector<TargetPrediction>& pred, const fs::path& path) {
    require(pred.size() == f.targets.size(), path.string(), "expected one prediction per target, got ", pred.size(),
            " for ", f.targets.size());
    const double scale = f.width <= 640 ? 3 : 1;  // small worlds drawn larger
    const int width = int(f.width * scale), image_height = int(f.height * scale), legend = 40;
    cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, image_height + legend);
    cairo_t* cr = cairo_create(surface);
    const int stride = cairo_image_surface_get_stride(surface);
    unsigned char* px = cairo_image_surface_get_data(surface);
    cairo_surface_flush(surface);
    for (int y = 0; y < image_height + legend; ++y)
        for (int x = 0; x < width; ++x) {
            const auto c = [&](int k) {  // a frame without an image (geometry only) is drawn on grey
                if (y >= image_height) return std::uint32_t(24);
                return f.image ? std::uint32_t(std::clamp((*f.image)(int(y / scale), int(x / scale), k), 0.0f, 1.0f) * 255)
                               : std::uint32_t(48);
            };
            *(reinterpret_cast<std::uint32_t*>(px + y * stride) + x) = (c(0) << 16) | (c(1) << 8) | c(2);
        }
    cairo_surface_mark_dirty(surface);
    // Blue (weight 0) to red (the largest weight a target gave one reference).
    const auto weight_colour = [&](double w) {
        cairo_set_source_rgb(cr, 0.2 + 0.8 * w, 0.35 * (1 - w) + 0.1, 1 - 0.9 * w);
    };
    const auto rect = [&](const Box2D& b, double line) {
        cairo_set_line_width(cr, line);
        cairo_rectangle(cr, b.x1() * scale, b.y1() * scale, b.width() * scale, b.height() * scale);
        cairo_stroke(cr);
    };
    cairo_select_font_face(cr, "sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
    cairo_set_font_size(cr, 11);
    // Labels on dark plates, each at the free place inside the image nearest to where it wants to
    // be (rows above and below, then columns aside): no label overlaps one placed before it.
    struct Plate {
        double x, y, w, h;
    };
    std::vector<Plate> placed;
    const auto label = [&](const std::string& text, double x, double y, double r, double g, double b) {
        cairo_text_extents_t e;
        cairo_text_extents(cr, text.c_str(), &e);
        const double w = e.x_advance + 4, h = 14;
        const auto free = [&](const Plate& q) {
            return q.x >= 0 && q.x + q.w <= width && q.y >= 0 && q.y + q.h <= image_height &&
                   std::none_of(placed.begin(), placed.end(), [&](const Plate& o) {
                       return q.x < o.x + o.w && o.x < q.x + q.w && q.y < o.y + o.h && o.y < q.y + q.h;
                   });
        };
        const double x0 = std::clamp(x, 0.0, std::max(0.0, width - w)), y0 = std::clamp(y, 0.0, std::max(0.0, image_height - h));
        Plate p{x0, y0, w, h};
        bool found = free(p);
        for (int column = 0; !found && column < 2 * int(width / w) + 2; ++column) {
            const double dx = (column % 2 ? 1 : -1) * w * ((column + 1) / 2);
            for (int row = 0; !found && row < 2 * int(image_height / h) + 2; ++row) {
                const Plate q{x0 + dx, y0 + (row % 2 ? 1 : -1) * (h + 1) * ((row + 1) / 2), w, h};
                if ((found = free(q))) p = q;
            }
        }
        placed.push_back(p);  // where no place is free (a crowded frame), at its own place
        if (p.x != x0 || p.y != y0) {  // moved: a thin leader back to where it belongs
            cairo_set_source_rgba(cr, r, g, b, 0.5);
            cairo_set_line_width(cr, 0.8);
            cairo_move_to(cr, p.x + (p.x < x0 ? p.w : 0), p.y + h / 2);
            cairo_line_to(cr, x0, y0 + (p.y < y0 ? 0 : h / 2));
            cairo_stroke(cr);
        }
        cairo_set_source_rgba(cr, 0, 0, 0, 0.7);
        cairo_rectangle(cr, p.x, p.y, p.w, p.h);
        cairo_fill(cr);
        cairo_set_source_rgb(cr, r, g, b);
        cairo_move_to(cr, p.x + 2, p.y + 11);
        cairo_show_text(cr, text.c_str());
    };
    char text[128];
    std::vector<bool> used(f.references.size(), false);
    for (std::size_t t = 0; t < pred.size(); ++t) {  // the lines first, under the boxes and labels
        const TargetPrediction& p = pred[t];
        double top = 0;
        for (const double w : p.weights) top = std::max(top, w);
        const Box2D& a = f.targets[t].box;
        for (std::size_t k = 0; k < p.references.size(); ++k) {
            const std::size_t r = std::size_t(p.references[k]);
            used[r] = true;
            const Box2D& b = f.references[r].box;
            weight_colour(top > 0 && k < p.weights.size() ? p.weights[k] / top : 0);
            cairo_set_line_width(cr, 1.5);
            cairo_move_to(cr, a.center_x() * scale, a.center_y() * scale);
            cairo_line_to(cr, b.center_x() * scale, b.center_y() * scale);
            cairo_stroke(cr);
        }
    }
    for (std::size_t r = 0; r < f.references.size(); ++r) {
        if (!used[r]) continue;
        const auto& ref = f.references[r];
        cairo_set_source_rgb(cr, 0.55, 0.8, 1);
        rect(ref.box, 1.5);
        std::snprintf(text, sizeof text, "%s %.1f m", r4d::to_string(ref.kind).c_str(), ref.distance);
        label(text, ref.box.x1() * scale, ref.box.y1() * scale - 15, 0.55, 0.8, 1);
    }
    for (std::size_t t = 0; t < pred.size(); ++t) {
        const TargetPrediction& p = pred[t];
        const Target& target = f.targets[t];
        cairo_set_source_rgb(cr, 1, 0.9, 0);
        rect(target.box, 2.5);
        std::string s = "#" + std::to_string(t) + " " + (std::snprintf(text, sizeof text, "%.1f m", p.distance), text);
        if (p.spread.known()) {
            const r4d::Interval i = p.interval(0.9);
            std::snprintf(text, sizeof text, " [%.1f, %.1f]", i.low, i.high);
            s += text;
        }
        if (target.distance) s += (std::snprintf(text, sizeof text, ", true %.1f m", *target.distance), text);
        label(s, target.box.x1() * scale, target.box.y2() * scale + 2, 1, 0.9, 0);
    }
    // The legend, one item after another: what the colours say, and the weight scale.
    cairo_set_font_size(cr, 11);
    const double ly = image_height + 24;
    double lx = 8;
    const auto item = [&](const char* s, double r, double g, double b) {
        cairo_set_source_rgb(cr, r, g, b);
        cairo_move_to(cr, lx, ly);
        cairo_show_text(cr, s);
        cairo_text_extents_t e;
        cairo_text_extents(cr, s, &e);
        lx += e.x_advance + 18;
    };
    item(pred.front().spread.known() ? "target: #, predicted [90 % interval], true" : "target: #, predicted, true", 1, 0.9, 0);
    item("reference: kind, distance", 0.55, 0.8, 1);
    item("line: fusion weight, of the target's largest: 0", 0.9, 0.9, 0.9);
    lx -= 12;
    for (int i = 0; i < 60; ++i) {
        weight_colour(i / 59.0);
        cairo_rectangle(cr, lx + i, ly - 9, 1, 10);
        cairo_fill(cr);
    }
    lx += 64;
    item("1", 0.9, 0.9, 0.9);
    cairo_destroy(cr);
    fs::create_directories(path.parent_path());
    const auto status = cairo_surface_write_to_png(surface, path.string().c_str());
    cairo_surface_destroy(surface);
    require(status == CAIRO_STATUS_SUCCESS, path.string(), "cannot write the frame picture");
}

// One drawing as `<stem>.svg` and `<stem>.png` (Cairo's SVG and image surfaces, the same code),
// each begun white, with black 11 pt sans and 1-unit lines.
inline void svg_and_png(const fs::path& stem, double width, double height, const std::function<void(cairo_t*)>& draw_chart) {
    fs::create_directories(stem.parent_path());
    const std::string svg = stem.string() + ".svg", png = stem.string() + ".png";
    const auto draw = [&](cairo_t* cr) {
        cairo_set_source_rgb(cr, 1, 1, 1);
        cairo_paint(cr);
        cairo_select_font_face(cr, "sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
        cairo_set_font_size(cr, 11);
        cairo_set_source_rgb(cr, 0, 0, 0);
        cairo_set_line_width(cr, 1);
        draw_chart(cr);
    };
    cairo_surface_t* vector = cairo_svg_surface_create(svg.c_str(), width, height);
    cairo_t* cr = cairo_create(vector);
    draw(cr);
    cairo_destroy(cr);
    cairo_surface_finish(vector);
    const auto svg_status = cairo_surface_status(vector);
    cairo_surface_destroy(vector);
    require(svg_status == CAIRO_STATUS_SUCCESS, svg, "cannot write the chart");
    cairo_surface_t* image = cairo_image_surface_create(CAIRO_FORMAT_RGB24, int(width), int(height));
    cr = cairo_create(image);
    draw(cr);
    cairo_destroy(cr);
    const auto png_status = cairo_surface_write_to_png(image, png.c_str());
    cairo_surface_destroy(image);
    require(png_status == CAIRO_STATUS_SUCCESS, png, "cannot write the chart");
}

namespace detail {
inline void text(cairo_t* cr, double x, double y, const std::string& s, double align = 0) {  // align 0.5: centred
    cairo_text_extents_t e;
    cairo_text_extents(cr, s.c_str(), &e);
    cairo_move_to(cr, x - align * e.x_advance, y);
    cairo_show_text(cr, s.c_str());
}
inline std::string number(double v, int decimals = 0) {
    char b[32];
    std::snprintf(b, sizeof b, "%.*f", decimals, v);
    return b;
}
}  // namespace detail

// `r4d evaluate --out DIR`'s pictures of an evaluation: DIR/scatter.{svg,png}, predicted against
// true distance per target (the 90 % interval as a bar where the model has a spread) with the
// diagonal and the +-10 % lines; DIR/per_range.{svg,png}, Abs Rel per true-distance bin with each
// bin's target count and share within 10 %.
inline void evaluation_charts(const r4d::eval::Evaluation& e, const fs::path& dir) {
    using detail::number;
    using detail::text;
    const double S = 440, left = 56, bottom = 44, top = 16, right = 16;
    double hi = 1;
    for (std::size_t i = 0; i < e.predictions.size(); ++i) hi = std::max({hi, e.predictions[i], e.ground_truths[i]});
    hi *= 1.05;
    const double side = S - left - right;
    const auto X = [&](double v) { return left + side * v / hi; };
    const auto Y = [&](double v) { return top + side * (1 - v / hi); };
    const double step = hi > 150 ? 50 : hi > 60 ? 20 : 10;
    svg_and_png(dir / "scatter", S, S, [&](cairo_t* cr) {
        cairo_rectangle(cr, X(0), Y(hi), side, side);
        cairo_stroke(cr);
        for (double v = 0; v <= hi; v += step) {
            text(cr, X(v), Y(0) + 15, number(v), 0.5);
            text(cr, X(0) - 5, Y(v) + 4, number(v), 1);
        }
        text(cr, X(hi / 2), Y(0) + 34, "true distance (m)", 0.5);
        cairo_save(cr);
        cairo_translate(cr, 14, Y(hi / 2));
        cairo_rotate(cr, -std::numbers::pi / 2);
        text(cr, 0, 0, "predicted distance (m)", 0.5);
        cairo_restore(cr);
        const auto line = [&](double slope, bool dashed) {
            const double dash = 4;
            cairo_set_dash(cr, &dash, dashed ? 1 : 0, 0);
            cairo_set_source_rgb(cr, 0.5, 0.5, 0.5);
            cairo_move_to(cr, X(0), Y(0));
            cairo_line_to(cr, X(std::min(hi, hi / slope)), Y(std::min(hi, hi * slope)));
            cairo_stroke(cr);
            cairo_set_dash(cr, nullptr, 0, 0);
        };
        line(1, false), line(1.1, true), line(0.9, true);
        const bool spreads = e.spreads.size() == e.predictions.size() && !e.spreads.empty();
        for (std::size_t i = 0; i < e.predictions.size(); ++i) {
            const double t = e.ground_truths[i], p = e.predictions[i];
            if (spreads && e.spreads[i].known()) {
                const r4d::Interval iv = r4d::spread_interval(p, e.spreads[i], 0.9);
                cairo_set_source_rgba(cr, 0.12, 0.47, 0.71, 0.25);
                cairo_move_to(cr, X(t), Y(std::min(iv.high, hi)));
                cairo_line_to(cr, X(t), Y(iv.low));
                cairo_stroke(cr);
            }
            const bool within = std::abs(p - t) < 0.1 * t;
            cairo_set_source_rgba(cr, within ? 0.12 : 0.84, within ? 0.47 : 0.15, within ? 0.71 : 0.16, 0.6);
            cairo_arc(cr, X(t), Y(std::min(p, hi)), 2, 0, 2 * std::numbers::pi);
            cairo_fill(cr);
        }
        cairo_set_source_rgb(cr, 0, 0, 0);
        text(cr, X(0) + 8, Y(hi) + 16,
             number(double(e.predictions.size())) + " targets; dashed: +-10 %" + (spreads ? "; bars: 90 % intervals" : ""));
    });
    const double W = 560, H = 320;
    const std::size_t bins = e.by_distance.size();
    double ymax = 0.05;
    for (const auto& b : e.by_distance)
        if (b.metrics) ymax = std::max(ymax, b.metrics->abs_rel * 1.2);
    const auto BX = [&](std::size_t i) { return left + (W - left - right) * (double(i) + 0.5) / double(std::max<std::size_t>(bins, 1)); };
    const auto BY = [&](double v) { return H - bottom - (H - bottom - top - 14) * v / ymax; };
    svg_and_png(dir / "per_range", W, H, [&](cairo_t* cr) {
        cairo_move_to(cr, left, BY(ymax));
        cairo_line_to(cr, left, BY(0));
        cairo_line_to(cr, W - right, BY(0));
        cairo_stroke(cr);
        for (int k = 0; k <= 4; ++k) text(cr, left - 5, BY(ymax * k / 4) + 4, number(100 * ymax * k / 4, 1) + "%", 1);
        const double bar = 0.6 * (W - left - right) / double(std::max<std::size_t>(bins, 1));
        for (std::size_t i = 0; i < bins; ++i) {
            const auto& b = e.by_distance[i];
            cairo_set_source_rgb(cr, 0, 0, 0);
            text(cr, BX(i), BY(0) + 15, number(b.lo) + (std::isinf(b.hi) ? "+" : "-" + number(b.hi)), 0.5);
            if (!b.metrics) continue;
            cairo_set_source_rgb(cr, 0.12, 0.47, 0.71);
            cairo_rectangle(cr, BX(i) - bar / 2, BY(b.metrics->abs_rel), bar, BY(0) - BY(b.metrics->abs_rel));
            cairo_fill(cr);
            cairo_set_source_rgb(cr, 0, 0, 0);
            text(cr, BX(i), BY(b.metrics->abs_rel) - 16, "n " + number(double(b.metrics->count)), 0.5);
            text(cr, BX(i), BY(b.metrics->abs_rel) - 4, number(100 * b.metrics->lt10) + "% <10%", 0.5);
        }
        text(cr, (left + W - right) / 2, H - 8, "true distance (m); bars: Abs Rel", 0.5);
    });
}

// One line of the per-range chart: a method's name and its metrics per distance bin.
struct RangeSeries {
    std::string name;
    const std::vector<r4d::eval::DistanceBin>& bins;
};

// Figure 5: Abs Rel per ground-truth distance bin, one line per method, as SVG.
inline void per_range_chart(const std::vector<RangeSeries>& rows, const fs::path& path) {
    const double W = 560, H = 320, left = 60, bottom = 40, top = 20, right = 150;
    double ymax = 0.05;
    std::size_t bins = 0;
    for (const RangeSeries& r : rows) {
        bins = std::max(bins, r.bins.size());
        for (const auto& b : r.bins)
            if (b.metrics) ymax = std::max(ymax, b.metrics->abs_rel);
    }
    std::ostringstream svg;
    svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='11'>\n"
        << "<rect width='100%' height='100%' fill='white'/>\n";
    const auto X = [&](std::size_t i) { return left + (W - left - right) * (double(i) + 0.5) / double(std::max<std::size_t>(bins, 1)); };
    const auto Y = [&](double v) { return H - bottom - (H - bottom - top) * v / ymax; };
    svg << "<line x1='" << left << "' y1='" << Y(0) << "' x2='" << W - right << "' y2='" << Y(0) << "' stroke='black'/>\n"
        << "<line x1='" << left << "' y1='" << Y(0) << "' x2='" << left << "' y2='" << top << "' stroke='black'/>\n";
    for (int k = 0; k <= 4; ++k) {
        const double v = ymax * k / 4;
        svg << "<text x='" << left - 6 << "' y='" << Y(v) + 4 << "' text-anchor='end'>" << std::lround(v * 1000) / 10.0
            << "%</text>\n";
    }
    if (!rows.empty())
        for (std::size_t i = 0; i < rows.front().bins.size(); ++i) {
            const auto& b = rows.front().bins[i];
            std::ostringstream label;
            label << b.lo << (std::isinf(b.hi) ? "+" : "-" + std::to_string(int(b.hi)));
            svg << "<text x='" << X(i) << "' y='" << H - bottom + 16 << "' text-anchor='middle'>" << label.str()
                << "</text>\n";
        }
    svg << "<text x='" << (left + W - right) / 2 << "' y='" << H - 6 << "' text-anchor='middle'>ground-truth distance (m)</text>\n"
        << "<text x='14' y='" << (H - bottom + top) / 2 << "' transform='rotate(-90 14 " << (H - bottom + top) / 2
        << ")' text-anchor='middle'>Abs Rel</text>\n";
    const char* colours[] = {"#1f77b4", "#ff7f0e", "#d62728", "#2ca02c", "#9467bd"};
    for (std::size_t m = 0; m < rows.size(); ++m) {
        const char* c = colours[m % 5];
        svg << "<polyline fill='none' stroke='" << c << "' stroke-width='2' points='";
        for (std::size_t i = 0; i < rows[m].bins.size(); ++i)
            if (const auto& b = rows[m].bins[i]; b.metrics) svg << X(i) << "," << Y(b.metrics->abs_rel) << " ";
        svg << "'/>\n<text x='" << W - right + 10 << "' y='" << top + 16 * (m + 1) << "' fill='" << c << "'>"
            << rows[m].name << "</text>\n";
    }
    svg << "</svg>\n";
    io::write_text_atomically(path, svg.str());
}

// One line of the calibration chart: a model's observed coverage at each expected coverage.
struct CoverageSeries {
    std::string name;
    std::vector<r4d::eval::CoveragePoint> curve;
};

// Expected against observed coverage of the central intervals, one line per model, and the
// diagonal a calibrated model lies on; as SVG.
inline void calibration_chart(const std::vector<CoverageSeries>& rows, const fs::path& path) {
    const double W = 420, H = 360, left = 55, bottom = 45, top = 20, right = 20, legend = 60;
    const double side = std::min(W - left - right, H - bottom - top - legend);
    const auto X = [&](double v) { return left + side * v; };
    const auto Y = [&](double v) { return top + side * (1 - v); };
    std::ostringstream svg;
    svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H
        << "' font-family='sans-serif' font-size='11'>\n<rect width='100%' height='100%' fill='white'/>\n"
        << "<rect x='" << X(0) << "' y='" << Y(1) << "' width='" << side << "' height='" << side
        << "' fill='none' stroke='black'/>\n"
        << "<line x1='" << X(0) << "' y1='" << Y(0) << "' x2='" << X(1) << "' y2='" << Y(1)
        << "' stroke='grey' stroke-dasharray='4 3'/>\n";
    for (int k = 0; k <= 4; ++k) {
        const double v = k / 4.0;
        svg << "<text x='" << X(0) - 6 << "' y='" << Y(v) + 4 << "' text-anchor='end'>" << 25 * k << "%</text>\n"
            << "<text x='" << X(v) << "' y='" << Y(0) + 15 << "' text-anchor='middle'>" << 25 * k << "%</text>\n";
    }
    svg << "<text x='" << X(0.5) << "' y='" << Y(0) + 32 << "' text-anchor='middle'>expected coverage (interval)</text>\n"
        << "<text x='14' y='" << Y(0.5) << "' transform='rotate(-90 14 " << Y(0.5)
        << ")' text-anchor='middle'>observed coverage</text>\n";
    const char* colours[] = {"#1f77b4", "#ff7f0e", "#d62728", "#2ca02c", "#9467bd"};
    for (std::size_t m = 0; m < rows.size(); ++m) {
        const char* c = colours[m % 5];
        svg << "<polyline fill='none' stroke='" << c << "' stroke-width='2' points='" << X(0) << "," << Y(0) << " ";
        for (const auto& p : rows[m].curve) svg << X(p.expected) << "," << Y(p.observed) << " ";
        svg << "'/>\n<text x='" << X(0) << "' y='" << Y(0) + 48 + 14 * double(m) << "' fill='" << c << "'>"
            << rows[m].name << "</text>\n";
    }
    svg << "</svg>\n";
    io::write_text_atomically(path, svg.str());
}

// One track of the tracks-over-time chart: per frame where it was a target, its time, true
// distance and each method's estimate; and every LiDAR measurement of it (also those nearer).
struct TrackPanel {
    std::string title;
    std::vector<double> time, truth;
    std::vector<std::pair<std::string, std::vector<double>>> estimates;  // name, one per time
    std::vector<std::pair<double, double>> lidar;                        // time, measured distance
    double lidar_range = 0;                                              // a dashed line where > 0
    // One method's 90 % intervals (low, high), one per time, as a band; empty: none.
    std::string interval_name{};
    std::vector<std::pair<double, double>> interval{};
};

// Distance against time, one panel per track side by side: the truth in black, LiDAR's
// measurements as green dots, each method's estimates as a line, one method's intervals as a
// grey band; as SVG.
inline void track_chart(const std::vector<TrackPanel>& panels, const fs::path& path) {
    require(!panels.empty(), "figures::track_chart", "no track to draw");
    const double PW = 360, PH = 280, left = 55, bottom = 40, top = 28, gap = 20, legend = 22;
    const double W = left + panels.size() * (PW + gap), H = top + PH + bottom + legend * 3;  // two legend rows
    const char* colours[] = {"#1f77b4", "#ff7f0e", "#d62728", "#9467bd"};
    std::ostringstream svg;
    svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H
        << "' font-family='sans-serif' font-size='11'>\n<rect width='100%' height='100%' fill='white'/>\n";
    for (std::size_t k = 0; k < panels.size(); ++k) {
        const TrackPanel& p = panels[k];
        double t0 = 1e300, t1 = -1e300, d0 = 1e300, d1 = -1e300;
        const auto extend = [&](double t, double d) {
            t0 = std::min(t0, t), t1 = std::max(t1, t), d0 = std::min(d0, d), d1 = std::max(d1, d);
        };
        for (std::size_t i = 0; i < p.time.size(); ++i) {
            extend(p.time[i], p.truth[i]);
            for (const auto& e : p.estimates) extend(p.time[i], e.second[i]);
        }
        for (const auto& [t, d] : p.lidar) extend(t, d);
        require(p.interval.empty() || p.interval.size() == p.time.size(), "figures::track_chart", "track '", p.title,
                "' has ", p.interval.size(), " intervals for ", p.time.size(), " times");
        for (std::size_t i = 0; i < p.interval.size(); ++i)
            extend(p.time[i], p.interval[i].first), extend(p.time[i], p.interval[i].second);
        require(t1 >= t0, "figures::track_chart", "track '", p.title, "' has nothing to draw");
        d0 = 10 * std::floor(d0 / 10), d1 = 10 * std::ceil(d1 / 10 + 1e-9), t1 = std::max(t1, t0 + 1);
        const double x0 = left + k * (PW + gap);
        const auto X = [&](double t) { return x0 + PW * (t - t0) / (t1 - t0); };
        const auto Y = [&](double d) { return top + PH * (1 - (d - d0) / (d1 - d0)); };
        svg << "<rect x='" << x0 << "' y='" << top << "' width='" << PW << "' height='" << PH
            << "' fill='none' stroke='black'/>\n<text x='" << x0 + PW / 2 << "' y='" << top - 10
            << "' text-anchor='middle'>" << p.title << "</text>\n";
        const double dstep = (d1 - d0) > 100 ? 20 : 10;
        for (double d = d0; d <= d1 + 1e-9; d += dstep)
            svg << "<text x='" << x0 - 5 << "' y='" << Y(d) + 4 << "' text-anchor='end'>" << d << "</text>\n";
        const double tstep = t1 - t0 > 20 ? 10 : t1 - t0 > 8 ? 5 : t1 - t0 > 4 ? 2 : 1;
        for (double t = tstep * std::ceil(t0 / tstep); t <= t1 + 1e-9; t += tstep)
            svg << "<text x='" << X(t) << "' y='" << top + PH + 15 << "' text-anchor='middle'>" << t << "</text>\n";
        svg << "<text x='" << x0 + PW / 2 << "' y='" << top + PH + 30 << "' text-anchor='middle'>time (s)</text>\n";
        if (p.lidar_range > d0 && p.lidar_range < d1)
            svg << "<line x1='" << x0 << "' y1='" << Y(p.lidar_range) << "' x2='" << x0 + PW << "' y2='"
                << Y(p.lidar_range) << "' stroke='#2ca02c' stroke-dasharray='4 3'/>\n";
        const auto line = [&](const std::vector<double>& v, const char* colour, double width) {
            svg << "<polyline fill='none' stroke='" << colour << "' stroke-width='" << width << "' points='";
            for (std::size_t i = 0; i < p.time.size(); ++i) svg << X(p.time[i]) << "," << Y(v[i]) << " ";
            svg << "'/>\n";
        };
        if (!p.interval.empty()) {  // the band: the highs forward, then the lows back
            svg << "<polygon fill='#bbbbbb' fill-opacity='0.5' stroke='none' points='";
            for (std::size_t i = 0; i < p.time.size(); ++i) svg << X(p.time[i]) << "," << Y(p.interval[i].second) << " ";
            for (std::size_t i = p.time.size(); i-- > 0;) svg << X(p.time[i]) << "," << Y(p.interval[i].first) << " ";
            svg << "'/>\n";
        }
        for (std::size_t m = 0; m < p.estimates.size(); ++m) line(p.estimates[m].second, colours[m % 4], 1.2);
        line(p.truth, "black", 2);
        for (const auto& [t, d] : p.lidar)
            svg << "<circle cx='" << X(t) << "' cy='" << Y(d) << "' r='2' fill='#2ca02c'/>\n";
    }
    svg << "<text x='14' y='" << top + PH / 2 << "' transform='rotate(-90 14 " << top + PH / 2
        << ")' text-anchor='middle'>distance (m)</text>\n";
    // The legend, one row under the panels: truth, LiDAR, the range, then the methods.
    double x = left, y = top + PH + bottom + legend;
    const auto entry = [&](const std::string& name, const std::string& style, bool dot = false) {
        const double wide = 30 + 6.2 * double(name.size());
        if (x + wide > W && x > left) x = left, y += 16;  // a second row
        if (dot) svg << "<circle cx='" << x + 8 << "' cy='" << y << "' r='2.5' " << style << "/>";
        else svg << "<line x1='" << x << "' y1='" << y << "' x2='" << x + 16 << "' y2='" << y << "' " << style << "/>";
        svg << "<text x='" << x + 22 << "' y='" << y + 4 << "'>" << name << "</text>\n";
        x += wide;
    };
    entry("truth", "stroke='black' stroke-width='2'");
    entry("LiDAR measurement", "fill='#2ca02c'", true);
    if (panels.front().lidar_range > 0) entry("LiDAR range", "stroke='#2ca02c' stroke-dasharray='4 3'");
    for (std::size_t m = 0; m < panels.front().estimates.size(); ++m)
        entry(panels.front().estimates[m].first, std::string("stroke='") + colours[m % 4] + "' stroke-width='2'");
    if (!panels.front().interval.empty())
        entry(panels.front().interval_name, "stroke='#bbbbbb' stroke-width='8' stroke-opacity='0.5'");
    svg << "</svg>\n";
    io::write_text_atomically(path, svg.str());
}

}  // namespace figures

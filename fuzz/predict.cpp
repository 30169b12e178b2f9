// fuzz_predict: Estimator::predict of a small geometry-only estimator on a batch of 1-3 frames
// built from the fuzzer's bytes: boxes anywhere and of any size, NaN and infinities, zero to
// thousands of references, odd image sizes, images and depth maps of the wrong size, and any
// graph options.
//
// The oracle is sharper than "no crash": a batch that graph::validate accepts is a valid input,
// so predict must then answer for every target with finite numbers, and may refuse it only in
// the one documented case (relative inference and a target without references). A frame that
// validate refuses must be refused by predict too, with an r4d::Error.
#include <fuzzer/FuzzedDataProvider.h>

#include <r4d/estimator.hpp>

#include <cmath>
#include <limits>

#include "harness.hpp"

namespace {

using namespace r4d;
using Geo = Estimator<backbone::None, nodes<BoxEmbedding<8>>, edges<SharedReference, GeoDistance<8>>,
                      fusion::Attention<1, 8>, heads<AbsoluteHead, RelativeHead>>;
// R4D-Relative: the distance from the references and the relative head.
using GeoRelative = Estimator<backbone::None, nodes<BoxEmbedding<8>>, edges<SharedReference, GeoDistance<8>>,
                              fusion::Attention<1, 8>, heads<RelativeHead, AbsoluteHead>>;

// Once the fuzzer's bytes run out, the remaining references come from an Rng seeded by the input.
class Source {
public:
    Source(const std::uint8_t* data, std::size_t size) : in_(data, size), rng_(in_.ConsumeIntegral<std::uint64_t>()) {}

    bool exhausted() { return in_.remaining_bytes() == 0; }
    template <class T>
    T integer(T lo, T hi) {
        if (exhausted()) {  // in 64 bits: hi - lo of an int range does not fit an int
            const auto span = static_cast<std::uint64_t>(std::int64_t{hi} - std::int64_t{lo});
            return static_cast<T>(std::int64_t{lo} + static_cast<std::int64_t>(rng_.below(span + 1)));
        }
        return in_.ConsumeIntegralInRange<T>(lo, hi);
    }
    bool flag() { return integer<int>(0, 1) == 1; }

    // A coordinate, size or distance: mostly plausible, sometimes extreme or non-finite.
    double number(double scale) {
        constexpr double inf = std::numeric_limits<double>::infinity();
        switch (integer<int>(0, 15)) {
            case 0: return std::numeric_limits<double>::quiet_NaN();
            case 1: return flag() ? inf : -inf;
            case 2: return 0.0;
            case 3: return flag() ? std::numeric_limits<double>::denorm_min() : -std::numeric_limits<double>::denorm_min();
            case 4: return flag() ? std::numeric_limits<double>::max() : std::numeric_limits<double>::lowest();
            case 5: return exhausted() ? 1e-300 : in_.ConsumeFloatingPoint<double>();
            case 6: return scale * std::ldexp(1.0, integer<int>(-80, 80));
            default: return exhausted() ? rng_.uniform(-0.2, 1.2) * scale : in_.ConsumeFloatingPointInRange(-0.2, 1.2) * scale;
        }
    }
    Box2D box(const Frame& f) {  // throws r4d::Error for non-finite or inverted corners
        const double x1 = number(f.width), y1 = number(f.height);
        return Box2D(x1, y1, x1 + number(0.3 * f.width), y1 + number(0.3 * f.height), "fuzz box");
    }
    Image image(int h, int w, int c) {
        Image img = xt::zeros<float>({static_cast<std::size_t>(h), static_cast<std::size_t>(w), static_cast<std::size_t>(c)});
        for (float& v : img) v = static_cast<float>(number(1.0));
        return img;
    }

private:
    FuzzedDataProvider in_;
    Rng rng_;
};

Frame make_frame(Source& s, int index) {
    Frame f;
    f.id = "fuzz" + std::to_string(index);
    f.width = s.flag() ? s.integer<int>(-3, 4000) : s.integer<int>(std::numeric_limits<int>::min(), std::numeric_limits<int>::max());
    f.height = s.flag() ? s.integer<int>(-3, 4000) : s.integer<int>(std::numeric_limits<int>::min(), std::numeric_limits<int>::max());
    // Images and depth maps are small (they cost memory); mostly their size differs from the frame's.
    if (s.integer<int>(0, 7) == 0) f.image = s.image(s.integer<int>(0, 16), s.integer<int>(0, 16), s.integer<int>(1, 4));
    if (s.integer<int>(0, 7) == 0) f.depth = s.image(s.integer<int>(0, 16), s.integer<int>(0, 16), 1);
    const int targets = s.integer<int>(0, 12);
    for (int t = 0; t < targets; ++t) f.targets.push_back({s.box(f), "Car", std::nullopt});
    const int refs = s.flag() ? s.integer<int>(0, 8) : s.integer<int>(0, 3000);
    for (int r = 0; r < refs; ++r)
        f.references.push_back({s.box(f), s.number(80.0), static_cast<ReferenceKind>(s.integer<int>(0, 3)),
                                s.flag() ? 1.0 : s.number(1.0), ""});
    return f;
}

bool finite(const std::vector<double>& v) {
    for (double x : v)
        if (!std::isfinite(x)) return false;
    return true;
}

}  // namespace

template <class Est>
int predict_and_check(Est& est, Source& s, std::vector<Frame>& frames, std::vector<const Frame*>& batch,
                      bool relative_inference);

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // One estimator of each kind for all inputs: predict reuses its buffers across calls, as in use.
    static Geo est;
    static GeoRelative relative;
    Source s(data, size);
    std::vector<Frame> frames;
    std::vector<const Frame*> batch;
    fuzz::guard([&] {
        const int n = s.integer<int>(1, 3);
        for (int i = 0; i < n; ++i) frames.push_back(make_frame(s, i));
    });
    if (frames.empty()) return 0;  // a box the fuzzer made was refused by Box2D: fine
    for (const Frame& f : frames) batch.push_back(&f);
    const bool relative_inference = s.flag();
    return relative_inference ? predict_and_check(relative, s, frames, batch, true)
                              : predict_and_check(est, s, frames, batch, false);
}

template <class Est>
int predict_and_check(Est& est, Source& s, std::vector<Frame>& frames, std::vector<const Frame*>& batch,
                      bool relative_inference) {
    graph::GraphOptions g;
    g.max_refs = s.integer<int>(-1, 64);
    g.selection = static_cast<graph::Selection>(s.integer<int>(0, 2));
    est.set_graph(g);
    // The lowest double as the clamp makes a NaN that std::max would hide visible (see below).
    est.set_min_distance(s.flag() ? 1.0 : std::numeric_limits<double>::lowest());
    const EstimatorOptions& opt = est.options();

    bool valid = opt.graph.max_refs >= 0;
    bool may_refuse = false;  // relative inference needs a reference per target
    for (const Frame& f : frames) {
        try {
            graph::validate(f);
        } catch (const Error&) {
            valid = false;
        }
        if (!f.targets.empty() && (f.references.empty() || opt.graph.max_refs == 0)) may_refuse = relative_inference;
    }

    std::vector<std::vector<TargetPrediction>> out;
    try {
        out = est.predict(std::span<const Frame* const>(batch));
    } catch (const Error& e) {
        if (valid && !may_refuse) {
            std::fprintf(stderr, "r4d fuzz: predict refused a batch that graph::validate accepts: %s\n", e.what());
            std::abort();
        }
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "r4d fuzz: unexpected exception (not r4d::Error): %s\n", e.what());
        std::abort();
    }
    fuzz::check(valid, "predict accepted a batch that graph::validate refuses");
    fuzz::check(out.size() == frames.size(), "one result per frame");
    for (std::size_t fi = 0; fi < frames.size(); ++fi) {
        const Frame& f = frames[fi];
        fuzz::check(out[fi].size() == f.targets.size(), "one prediction per target");
        const std::size_t expected_refs = std::min<std::size_t>(f.references.size(), static_cast<std::size_t>(opt.graph.max_refs));
        for (const TargetPrediction& p : out[fi]) {
            fuzz::check(std::isfinite(p.distance) && p.distance >= opt.min_distance, "non-finite or unclamped distance");
            fuzz::check(p.distance != std::numeric_limits<double>::lowest(), "a NaN distance was hidden by the clamp");
            fuzz::check(p.references.size() == expected_refs && p.weights.size() == expected_refs &&
                            p.relative.size() == expected_refs,
                        "wrong number of references in a prediction");
            fuzz::check(finite(p.weights) && finite(p.relative), "non-finite fusion weight or relative distance");
            double sum = 0;
            for (std::size_t k = 0; k < expected_refs; ++k) {
                fuzz::check(p.references[k] >= 0 && static_cast<std::size_t>(p.references[k]) < f.references.size(),
                            "reference index out of range");
                fuzz::check(p.weights[k] >= 0 && p.weights[k] <= 1, "fusion weight outside [0, 1]");
                sum += p.weights[k];
            }
            fuzz::check(expected_refs == 0 || std::abs(sum - 1.0) < 1e-3, "fusion weights do not sum to 1");
        }
    }
    return 0;
}

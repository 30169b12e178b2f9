#pragma once
// SVR baseline (the R4D paper's first baseline): epsilon-support-vector regression with an RBF
// kernel from the target's 2D box alone, through Debian's libsvm (link r4d::baselines).
//
// Inputs: the box's pixel height h and width w (the paper's), or (1/h, 1/w) with
// SvrFeatures::inverse (distance is close to linear in 1/h), each standardised with the training
// set's mean and standard deviation (unless standardise is off), so gamma is in units of
// standardised features. Output: the distance in metres (epsilon is in metres too);
// predictions are clamped to at least min_distance, since an RBF regression can undershoot.
//
// Hyper-parameters: the defaults (pixels, C 10, gamma 8, epsilon 0.5) are a good start on
// KITTI; r4d-reproduce kitti chooses C and gamma per fold on a drive-disjoint inner validation
// fold (experiments/kitti_protocol.hpp). libsvm's training time grows about quadratically with the sample count: above
// max_samples targets a seeded random subset is used (KITTI's ~3400 training targets fit whole
// and train in under a second here).
#include <svm.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "r4d/baselines/samples.hpp"
#include "r4d/core/random.hpp"

namespace r4d::baselines {

enum class SvrFeatures {
    pixels,   // (h, w)
    inverse,  // (1/h, 1/w)
};

struct SvrOptions {
    double C = 10.0;
    double gamma = 8.0;    // RBF exp(-gamma |x - x'|^2) on standardised features
    double epsilon = 0.5;  // metres: the half-width of the insensitive tube
    SvrFeatures features = SvrFeatures::pixels;
    // Standardise each feature with the training set's mean and deviation; false feeds the raw
    // pixel values to libsvm (as a plain libsvm or scikit-learn call does).
    bool standardise = true;
    std::size_t max_samples = 8000;  // larger training sets are subsampled (seeded)
    std::uint64_t seed = 1;
    double min_distance = 1.0;       // metres
    double tolerance = 1e-3;         // libsvm's stopping criterion
    double cache_mb = 200;           // libsvm's kernel cache
};

// libsvm's own defaults (svm-train without options: C 1, gamma 1 / feature count, epsilon 0.1)
// on raw (h, w) pixels: what an SVR baseline gets without scaling or tuning. On pixel scales
// gamma 0.5 makes the RBF kernel a few pixels wide, so it interpolates poorly between training
// boxes (docs/results.md, kitti section, for what that costs on KITTI).
inline SvrOptions libsvm_default_svr_options() {
    SvrOptions o;
    o.C = 1.0;
    o.gamma = 0.5;
    o.epsilon = 0.1;
    o.standardise = false;
    return o;
}

class SVR {
public:
    explicit SVR(SvrOptions options = {}) : opt_(options) {
        require(opt_.C > 0 && opt_.gamma > 0 && opt_.epsilon >= 0 && opt_.max_samples >= 1 && opt_.tolerance > 0 &&
                    opt_.cache_mb > 0 && std::isfinite(opt_.C) && std::isfinite(opt_.gamma) &&
                    std::isfinite(opt_.epsilon),
                "baselines::SVR", "C, gamma, tolerance, cache_mb and max_samples must be positive and finite, "
                "epsilon >= 0");
    }

    const SvrOptions& options() const { return opt_; }
    bool fitted() const { return model_ != nullptr; }
    int support_vectors() const { return model_ ? svm_get_nr_sv(model_.get()) : 0; }

    // Trains on every target of `train` (its ground-truth distance).
    void fit(std::span<const Frame> train) {
        auto samples = training_samples(train, "baselines::SVR::fit");
        if (samples.size() > opt_.max_samples) {  // seeded partial Fisher-Yates: a uniform subset
            Rng rng(opt_.seed);
            for (std::size_t i = 0; i < opt_.max_samples; ++i)
                std::swap(samples[i], samples[i + rng.below(samples.size() - i)]);
            samples.resize(opt_.max_samples);
        }
        const std::size_t n = samples.size();
        // Standardisation from the training set.
        for (int k = 0; k < 2; ++k) {
            double sum = 0, sq = 0;
            for (const auto& s : samples) {
                const double v = raw_feature(s, k);
                sum += v, sq += v * v;
            }
            mean_[k] = sum / static_cast<double>(n);
            const double var = sq / static_cast<double>(n) - mean_[k] * mean_[k];
            scale_[k] = var > 1e-12 * std::max(1.0, mean_[k] * mean_[k]) ? std::sqrt(var) : 1.0;
            if (!opt_.standardise) mean_[k] = 0, scale_[k] = 1;
        }
        // libsvm keeps pointers into the problem's nodes in the model: both live in this object.
        model_.reset();
        nodes_.assign(3 * n, svm_node{-1, 0.0});
        rows_.resize(n);
        labels_.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            write_nodes(samples[i], &nodes_[3 * i]);
            rows_[i] = &nodes_[3 * i];
            labels_[i] = *samples[i].target->distance;
        }
        svm_problem problem{static_cast<int>(n), labels_.data(), rows_.data()};
        svm_parameter param{};
        param.svm_type = EPSILON_SVR;
        param.kernel_type = RBF;
        param.gamma = opt_.gamma;
        param.C = opt_.C;
        param.p = opt_.epsilon;
        param.eps = opt_.tolerance;
        param.cache_size = opt_.cache_mb;
        param.shrinking = 1;
        param.probability = 0;  // no internal cross-validation: no use of rand(), fully deterministic
        param.nr_weight = 0;
        if (const char* error = svm_check_parameter(&problem, &param))
            throw Error("baselines::SVR::fit", std::string("libsvm rejected the parameters: ") + error);
        svm_set_print_string_function(&quiet);
        model_.reset(svm_train(&problem, &param));
        require(model_ != nullptr, "baselines::SVR::fit", "libsvm returned no model");
    }

    // One prediction per target of each frame, in order.
    std::vector<std::vector<Prediction>> predict(std::span<const Frame* const> frames) const {
        require(fitted(), "baselines::SVR::predict", "the SVR has not been fitted");
        const auto samples = target_samples(frames, false, "baselines::SVR::predict");
        return per_frame(frames, samples, [&](const TargetSample& s) {
            svm_node x[3];
            write_nodes(s, x);
            const double d = svm_predict(model_.get(), x);
            require(std::isfinite(d), "baselines::SVR::predict", "non-finite prediction for a target of frame '",
                    s.frame->id, "'");
            return std::max(opt_.min_distance, d);
        });
    }

private:
    struct ModelDeleter {
        void operator()(svm_model* m) const { svm_free_and_destroy_model(&m); }
    };
    static void quiet(const char*) {}

    double raw_feature(const TargetSample& s, int k) const {
        const double v = k == 0 ? s.target->box.height() : s.target->box.width();  // > 0: validated
        return opt_.features == SvrFeatures::inverse ? 1.0 / v : v;
    }
    void write_nodes(const TargetSample& s, svm_node* x) const {
        for (int k = 0; k < 2; ++k) x[k] = svm_node{k + 1, (raw_feature(s, k) - mean_[k]) / scale_[k]};
        x[2] = svm_node{-1, 0.0};
    }

    SvrOptions opt_;
    double mean_[2]{0, 0}, scale_[2]{1, 1};
    std::vector<svm_node> nodes_;
    std::vector<svm_node*> rows_;
    std::vector<double> labels_;
    std::unique_ptr<svm_model, ModelDeleter> model_;  // declared last: destroyed before the nodes
};

}  // namespace r4d::baselines

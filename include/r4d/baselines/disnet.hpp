#pragma once
// DisNet baseline (Haseeb et al. 2018): an MLP of three hidden layers of 100 SELU units from the
// target's 2D box and its class's size prior to its distance.
//
// Inputs (6): 1/h, 1/w and 1/diagonal of the box, each normalised by the image's (h / H, w / W,
// diag / image diagonal), and the class's average height, width and length in metres. Each input
// is standardised with the training set's mean and standard deviation (stored with the weights
// as the frozen buffers scaler.mean / scaler.std), which plain SGD on inputs of 1..40 needs.
// Output: distance / distance_scale; loss SmoothL1 (beta 0.05 network units = 5 m at the default
// 100 m scale, as the estimator's), AdamW with a cosine learning-rate decay, minibatches drawn
// by r4d::Rng: for one seed and thread count, training is deterministic bit for bit.
//
// Size priors: the class averages (height x width x length) over the labels of KITTI's train
// split: Car 1.53 x 1.62 x 3.89 m, Van 2.19 x 1.92 x 5.15 m, Truck 3.35 x 2.60 x 9.16 m. A target of
// a class without a prior is an error. epochs and lr: r4d-reproduce kitti chooses them per fold
// on a drive-disjoint inner validation fold (experiments/kitti_protocol.hpp); the defaults (200,
// 3e-3) are a good start.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <numeric>
#include <span>
#include <string>
#include <vector>

#include "r4d/baselines/samples.hpp"
#include "r4d/core/random.hpp"
#include "r4d/io/weights.hpp"
#include "r4d/nn/activation.hpp"
#include "r4d/nn/loss.hpp"
#include "r4d/nn/mlp.hpp"
#include "r4d/nn/optim.hpp"
#include "r4d/nn/schedule.hpp"

namespace r4d::baselines {

struct SizePrior {
    double height = 0, width = 0, length = 0;  // metres
};

inline std::map<std::string, SizePrior> kitti_size_priors() {
    return {{"Car", {1.53, 1.62, 3.89}}, {"Van", {2.19, 1.92, 5.15}}, {"Truck", {3.35, 2.60, 9.16}}};
}

struct DisNetOptions {
    int epochs = 200;
    int batch = 64;
    double lr = 3e-3;
    double weight_decay = 1e-4;
    double beta = 0.05;             // SmoothL1 beta in network units
    double distance_scale = 100.0;  // metres per network unit
    double min_distance = 1.0;      // predictions are clamped to at least this (metres)
    std::uint64_t seed = 1;
    std::map<std::string, SizePrior> priors = kitti_size_priors();
};

class DisNet {
public:
    static constexpr int input_count = 6;

    explicit DisNet(DisNetOptions options = {}) : opt_(std::move(options)) {
        require(opt_.epochs >= 1 && opt_.batch >= 1 && opt_.lr > 0 && opt_.weight_decay >= 0 && opt_.beta > 0 &&
                    opt_.distance_scale > 0 && std::isfinite(opt_.lr) && std::isfinite(opt_.distance_scale),
                "baselines::DisNet", "epochs, batch, lr, beta and distance_scale must be positive");
        for (const auto& [name, p] : opt_.priors)
            require(p.height > 0 && p.width > 0 && p.length > 0 && std::isfinite(p.height + p.width + p.length),
                    "baselines::DisNet", "size prior of '", name, "' must be positive and finite");
        Rng rng(opt_.seed);
        mlp_ = nn::MLP<nn::SELU>({input_count, 100, 100, 100, 1}, rng, {.norm = false, .last_activation = false});
        mean_ = nn::Parameter(std::vector<std::int64_t>{input_count}, 1, input_count, true);
        std_ = nn::Parameter(std::vector<std::int64_t>{input_count}, 1, input_count, true);
        std_.value.setOnes();
    }

    const DisNetOptions& options() const { return opt_; }

    // Parameters: mlp.layers.<i>.linear.{weight,bias}; buffers scaler.mean, scaler.std.
    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        mlp_.visit_parameters(f, nn::join(prefix, "mlp"));
        f(nn::join(prefix, "scaler.mean"), mean_);
        f(nn::join(prefix, "scaler.std"), std_);
    }

    // Trains on every target of `train`, from the current weights (a new DisNet: its seeded
    // initialisation); returns the last epoch's mean loss.
    double fit(std::span<const Frame> train) {
        const auto samples = training_samples(train, "baselines::DisNet::fit");
        const auto n = static_cast<Eigen::Index>(samples.size());
        Matrix x = raw_inputs(samples, "baselines::DisNet::fit");
        Matrix y(n, 1);
        for (Eigen::Index i = 0; i < n; ++i)
            y(i, 0) = static_cast<float>(*samples[static_cast<std::size_t>(i)].target->distance / opt_.distance_scale);
        for (Eigen::Index k = 0; k < input_count; ++k) {
            const double m = x.col(k).cast<double>().mean();
            const double var = (x.col(k).cast<double>().array() - m).square().mean();
            mean_.value(0, k) = static_cast<float>(m);
            std_.value(0, k) = var > 1e-12 ? static_cast<float>(std::sqrt(var)) : 1.0f;
        }
        standardise(x);

        const std::int64_t per_epoch = (n + opt_.batch - 1) / opt_.batch;
        const nn::Schedule schedule = nn::cosine_decay(per_epoch * opt_.epochs, 0.01);
        nn::AdamW optimizer({.lr = opt_.lr, .weight_decay = opt_.weight_decay});
        nn::SmoothL1Loss loss(static_cast<float>(opt_.beta));
        Rng rng(opt_.seed ^ 0xd15e7ULL);
        std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
        std::iota(order.begin(), order.end(), Eigen::Index{0});
        Matrix xb, yb;
        double epoch_loss = 0;
        std::int64_t iter = 0;
        for (int epoch = 0; epoch < opt_.epochs; ++epoch) {
            for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
            double sum = 0;
            for (Eigen::Index b = 0; b < n; b += opt_.batch) {
                const Eigen::Index rows = std::min<Eigen::Index>(opt_.batch, n - b);
                resize(xb, rows, input_count);
                resize(yb, rows, 1);
                for (Eigen::Index r = 0; r < rows; ++r) {
                    xb.row(r) = x.row(order[static_cast<std::size_t>(b + r)]);
                    yb(r, 0) = y(order[static_cast<std::size_t>(b + r)], 0);
                }
                nn::zero_grad(*this);
                sum += loss.forward(mlp_.forward(xb), yb);
                mlp_.backward(loss.grad());
                optimizer.set_lr(opt_.lr * schedule(iter++));
                optimizer.step(*this);
            }
            epoch_loss = sum / static_cast<double>(per_epoch);
            require(std::isfinite(epoch_loss), "baselines::DisNet::fit", "loss became non-finite at epoch ", epoch + 1);
        }
        return epoch_loss;
    }

    // One prediction per target of each frame, in order.
    std::vector<std::vector<Prediction>> predict(std::span<const Frame* const> frames) {
        const auto samples = target_samples(frames, false, "baselines::DisNet::predict");
        if (samples.empty()) return std::vector<std::vector<Prediction>>(frames.size());
        Matrix x = raw_inputs(samples, "baselines::DisNet::predict");
        standardise(x);
        const Matrix& out = mlp_.forward(x);
        std::size_t i = 0;
        return per_frame(frames, samples, [&](const TargetSample& s) {
            const double d = out(static_cast<Eigen::Index>(i++), 0) * opt_.distance_scale;
            require(std::isfinite(d), "baselines::DisNet::predict", "non-finite prediction for a target of frame '",
                    s.frame->id, "'");
            return std::max(opt_.min_distance, d);
        });
    }

    void save(const std::filesystem::path& path) { io::save_weights(*this, path, {{"r4d.signature", signature}}); }
    void load(const std::filesystem::path& path) {
        const auto file = io::read_safetensors(path);
        const auto it = file.metadata.find("r4d.signature");
        require(it != file.metadata.end() && it->second == signature, path.string(), "not a DisNet weight file");
        io::load_weights(*this, file, {}, path.string());
    }

private:
    static constexpr const char* signature = "DisNet<6,100,100,100,1>";

    Matrix raw_inputs(const std::vector<TargetSample>& samples, const char* where) const {
        Matrix x(static_cast<Eigen::Index>(samples.size()), input_count);
        for (std::size_t i = 0; i < samples.size(); ++i) {
            const Box2D& b = samples[i].target->box;
            const double W = samples[i].frame->width, H = samples[i].frame->height;
            const auto prior = opt_.priors.find(samples[i].target->type);
            require(prior != opt_.priors.end(), where, "no size prior for class '", samples[i].target->type,
                    "' (target of frame '", samples[i].frame->id, "')");
            const double v[input_count] = {H / b.height(),
                                           W / b.width(),
                                           std::hypot(W, H) / std::hypot(b.width(), b.height()),
                                           prior->second.height,
                                           prior->second.width,
                                           prior->second.length};
            for (int k = 0; k < input_count; ++k) x(static_cast<Eigen::Index>(i), k) = static_cast<float>(v[k]);
        }
        return x;
    }
    void standardise(Matrix& x) const {
        x = (x.rowwise() - mean_.value.row(0)).array().rowwise() / std_.value.row(0).array();
    }

    DisNetOptions opt_;
    nn::MLP<nn::SELU> mlp_;
    nn::Parameter mean_, std_;
};

}  // namespace r4d::baselines

#pragma once
// Training an estimator: epochs over frames in shuffled batches, distance augmentation, Adam(W)
// with warm-up then step or cosine decay, gradient clipping, evaluation on a validation split
// after every epoch with the paper's metrics, the best checkpoint kept, a progress line, and a
// training state written after every epoch from which an interrupted run continues.
//
// Distance augmentation (the paper's): per target (or per frame) one offset o ~ N(0, sigma^2)
// is added to the target's label and to every reference distance that target sees, so relative
// distances stay fixed and the absolute head cannot lean on a prior of the distance alone. It is
// off at evaluation.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <concepts>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "r4d/core/box_noise.hpp"
#include "r4d/core/random.hpp"
#include "r4d/core/frame.hpp"
#include "r4d/eval/evaluate.hpp"
#include "r4d/io/file_lock.hpp"
#include "r4d/io/weights.hpp"
#include "r4d/model/losses.hpp"
#include "r4d/nn/linear.hpp"
#include "r4d/nn/parameter.hpp"
#include "r4d/nn/optim.hpp"
#include "r4d/nn/schedule.hpp"

namespace r4d::train {

struct Augmentation {
    double sigma = 200.0;    // metres; the paper uses 200 (its long-range set) and 50 (KITTI)
    bool per_frame = false;  // one offset for the whole frame instead of one per target
};

enum class Decay { step, cosine };

struct EpochReport {
    int epoch = 0;
    double train_loss = 0;
    std::optional<eval::Metrics> val;
    double seconds = 0;
};

struct TrainerOptions {
    int epochs = 24;
    int batch_frames = 4;
    double lr = 1e-3;
    double weight_decay = 1e-4;       // AdamW's decoupled decay
    // Linear warm-up over this many iterations, at most half of the run's (a short run would
    // otherwise never leave it: fit() says so when it shortens the warm-up).
    int warmup_iters = 50;
    Decay decay = Decay::cosine;
    std::vector<std::int64_t> step_epochs{16, 22};  // x0.1 at these epochs (Decay::step)
    double clip_norm = 10.0;
    LossWeights loss{};
    std::optional<Augmentation> augmentation{};  // none: no distance augmentation
    // Box jitter (core/box_noise.hpp): every training batch sees its target and reference boxes
    // with each edge moved by this fraction of the box side, drawn anew each time; 0 = off. A
    // regulariser against memorising exact label boxes.
    double box_jitter = 0;
    // Reference dropout: every training batch sees each reference with this probability removed,
    // drawn anew each time; 0 = off. Keeps the target's own path good and the model from leaning
    // on one scene's references.
    double reference_dropout = 0;
    std::uint64_t seed = 7;
    // What a CNN trunk's convolutions train on (Estimator::set_training_engine): oneDNN where built
    // in, else r4d's own code (the reference). Both are fp32 and deterministic; they differ in
    // float rounding only, so a training state resumes under either.
    nn::Engine engine = nn::fastest_exact_engine();
    // bf16: the trunk's convolutions multiply in bf16 (oneDNN; a CPU with AVX512_BF16 or AMX),
    // with fp32 sums, gradients, parameters and optimiser (mixed precision). Not exact: part of
    // the training state's identity. Models without a trunk train in fp32 either way.
    nn::Precision precision = nn::Precision::fp32;
    std::filesystem::path checkpoint{};         // when set: the best epoch's weights, by val abs_rel
    // With validation frames: fit() ends with the best epoch's weights (by val abs_rel), not the
    // last epoch's; TrainReport::best_epoch says which.
    bool keep_best = false;
    // When set: after every epoch the whole training state (weights, optimiser moments, random
    // state, the epochs' reports) is written there atomically, and fit() on the same options and
    // frames continues from it: an interrupted run resumed gives the uninterrupted run's numbers
    // bit for bit. A state of other options or frames is an error. The Trainer holds a lock on
    // <resume>.lock from its construction to its end: a second one on the same state is refused
    // when it is made, naming the first's process.
    std::filesystem::path resume{};
    bool restart = false;  // true: an existing state at `resume` is discarded (once the lock is held)
    // Called after every epoch (after the state is written); false stops training there: early
    // stopping, or a tool's interrupt (the run then continues from `resume`).
    std::function<bool(const EpochReport&)> on_epoch{};
    // automatic: on a terminal a line redrawn in place, elsewhere (a log, CI) one line per epoch.
    enum class Progress { automatic, never } progress = Progress::automatic;
    std::string label{};                        // shown in the progress line
};


struct TrainReport {
    std::vector<EpochReport> epochs;
    int best_epoch = -1;
    double best_abs_rel = std::numeric_limits<double>::infinity();
    double seconds = 0;
};

// A short stable name for a text (FNV-1a, 16 hex digits): the same on every platform.
inline std::string digest(std::string_view text) {
    std::uint64_t h = 1469598103934665603ull;
    for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    return hex;
}

// A digest of frames' contents (ids, target boxes and distances, reference distances): two
// worlds of one size share their frame ids, not their labels.
inline std::string frames_digest(std::span<const Frame* const> frames) {
    std::ostringstream os;
    os.precision(17);
    for (const Frame* f : frames) {
        os << f->id << ':';
        for (const Target& t : f->targets) os << t.box.x1() << ',' << t.box.y2() << ',' << t.distance.value_or(0) << ';';
        for (const Reference& r : f->references) os << r.distance << ';';
    }
    return digest(os.str());
}

// Draws the augmentation offsets of one batch: one per target, in batch order. A target of a
// frame without references (none given, or all dropped from this batch) keeps its label: with no
// reference to shift along, an offset would only be noise on the label, and the model would learn
// to answer such targets with a guess (a 4000-frame world's reference-less targets came out at 1
// to 800 m). Its draw is still made, so the other targets' offsets do not move.
inline std::vector<double> draw_offsets(std::span<const Frame* const> batch, const std::optional<Augmentation>& aug,
                                        Rng& rng) {
    std::vector<double> offsets;
    if (!aug) return offsets;
    for (const Frame* f : batch) {
        const double frame_offset = aug->per_frame ? rng.normal(0.0, aug->sigma) : 0.0;
        for (std::size_t t = 0; t < f->targets.size(); ++t) {
            const double o = aug->per_frame ? frame_offset : rng.normal(0.0, aug->sigma);
            offsets.push_back(f->references.empty() ? 0.0 : o);
        }
    }
    return offsets;
}

// What Trainer needs of a model: a training step over a batch (with the augmentation offsets and
// the loss weights), its parameters for the optimiser, a training switch, predict for the
// validation metrics and save for checkpoints. r4d::Estimator meets it; so may a user's own model.
template <class E>
concept Trainable = requires(E e, std::span<const Frame* const> batch, std::span<const double> offsets,
                             const LossWeights& w, const std::filesystem::path& path) {
    { e.train_step(batch, offsets, w) } -> std::convertible_to<StepLosses>;
    e.visit_parameters([](const std::string&, nn::Parameter&) {});
    e.train(true);
    e.predict(batch);
    e.save(path);
};

template <Trainable Estimator>
class Trainer {
public:
    explicit Trainer(TrainerOptions options = {}) : opt_(std::move(options)) {
        require(opt_.epochs >= 1 && opt_.batch_frames >= 1 && opt_.lr > 0, "train::Trainer",
                "epochs, batch_frames and lr must be positive");
        require(!opt_.augmentation || (opt_.augmentation->sigma >= 0 && std::isfinite(opt_.augmentation->sigma)),
                "train::Trainer", "augmentation sigma must be finite and >= 0");
        check_box_noise_fraction(opt_.box_jitter);
        require(opt_.reference_dropout >= 0 && opt_.reference_dropout < 1, "train::Trainer",
                "reference_dropout must be in [0, 1), got ", opt_.reference_dropout);
        if (!opt_.resume.empty()) {
            lock_.emplace(opt_.resume.string() + ".lock", "another training run is using this training state",
                          io::FileLock::File::remove);
            if (opt_.restart) std::filesystem::remove(opt_.resume);
        }
    }

    // Trains on `train_frames` (frames without targets are skipped); evaluates on `val_frames`
    // after every epoch when it is not empty. Frames of one batch share an image size.
    TrainReport fit(Estimator& est, std::span<const Frame> train_frames, std::span<const Frame> val_frames = {}) {
        std::vector<const Frame*> usable;
        for (const Frame& f : train_frames)
            if (!f.targets.empty()) usable.push_back(&f);
        require(!usable.empty(), "train::Trainer::fit", "no training frame has a target");
        if constexpr (requires { est.set_training_engine(opt_.engine, opt_.precision); })
            est.set_training_engine(opt_.engine, opt_.precision);
        const auto batches_per_epoch = static_cast<std::int64_t>(batch_count(usable));
        const std::int64_t total = batches_per_epoch * opt_.epochs;
        const nn::Schedule decay = opt_.decay == Decay::cosine
                                       ? nn::cosine_decay(total, 0.01)
                                       : nn::step_decay_epochs(opt_.step_epochs, batches_per_epoch);
        const int warmup = static_cast<int>(std::min<std::int64_t>(opt_.warmup_iters, total / 2));
        if (warmup < opt_.warmup_iters && opt_.progress != TrainerOptions::Progress::never)
            std::fprintf(stderr, "%s%swarm-up of %d iterations shortened to %d, half of this run's %lld\n",
                         opt_.label.c_str(), opt_.label.empty() ? "" : ": ", opt_.warmup_iters, warmup,
                         static_cast<long long>(total));
        const nn::Schedule schedule = warmup > 0 ? nn::sequence(nn::linear_warmup(warmup), warmup, decay) : decay;
        nn::AdamW optimizer({.lr = opt_.lr, .weight_decay = opt_.weight_decay});
        Rng rng(opt_.seed);
        TrainReport report;
        const auto start = std::chrono::steady_clock::now();
        std::int64_t iter = 0;
        double resumed_seconds = 0;  // spent before the restart
        const std::string run = fingerprint(est, usable);
        const std::vector<const Frame*> original = usable;  // each epoch shuffles the last epoch's order
        best_.clear();
        if (!opt_.resume.empty() && std::filesystem::exists(opt_.resume))
            restore(est, optimizer, rng, iter, report, resumed_seconds, run, original, usable);
        const int first_epoch = static_cast<int>(report.epochs.size()) + 1;
        for (int epoch = first_epoch; epoch <= opt_.epochs; ++epoch) {
            const auto epoch_start = std::chrono::steady_clock::now();
            shuffle(usable, rng);
            est.train(true);
            double loss_sum = 0;
            int loss_count = 0;
            for (auto& batch : batches(usable, rng)) {
                if (opt_.box_jitter > 0 || opt_.reference_dropout > 0) perturb(batch, rng);
                const auto offsets = draw_offsets(batch, opt_.augmentation, rng);
                nn::zero_grad(est);
                const StepLosses l = est.train_step(batch, offsets, opt_.loss);
                require(std::isfinite(l.total), "train::Trainer::fit", "loss became non-finite at epoch ", epoch,
                        ", iteration ", iter);
                nn::clip_grad_norm(est, opt_.clip_norm);
                optimizer.set_lr(opt_.lr * schedule(iter));
                optimizer.step(est);
                loss_sum += l.total;
                ++loss_count;
                ++iter;
                show(epoch, iter, total, loss_sum / loss_count, optimizer.lr(), start, false);
            }
            EpochReport er{epoch, loss_sum / std::max(1, loss_count), std::nullopt, 0};
            if (!val_frames.empty()) {
                est.train(false);
                er.val = eval::evaluate(est, val_frames).metrics;
                if (er.val->abs_rel < report.best_abs_rel) {
                    report.best_abs_rel = er.val->abs_rel;
                    report.best_epoch = epoch;
                    if (!opt_.checkpoint.empty()) est.save(opt_.checkpoint);
                    if (opt_.keep_best) best_ = weights_of(est);
                }
            }
            er.seconds = seconds_since(epoch_start);
            report.epochs.push_back(er);
            if (!opt_.resume.empty())
                save_state(est, optimizer, rng, iter, report, resumed_seconds + seconds_since(start), run, original, usable);
            show(epoch, iter, total, er.train_loss, optimizer.lr(), start, true, er.val ? &*er.val : nullptr);
            if (opt_.on_epoch && !opt_.on_epoch(er)) break;
        }
        if (opt_.keep_best && !best_.empty()) set_weights(est, best_);
        est.train(false);
        const bool trained = static_cast<int>(report.epochs.size()) > first_epoch - 1;
        report.seconds = resumed_seconds + (trained ? seconds_since(start) : 0.0);  // a finished state: its own time
        return report;
    }

private:
    // What a resumed run must share with the one that wrote the state.
    std::string fingerprint(Estimator& est, const std::vector<const Frame*>& usable) const {
        nlohmann::json j = {{"epochs", opt_.epochs}, {"batch_frames", opt_.batch_frames}, {"lr", opt_.lr},
                            {"weight_decay", opt_.weight_decay}, {"warmup_iters", opt_.warmup_iters},
                            {"decay", static_cast<int>(opt_.decay)}, {"step_epochs", opt_.step_epochs},
                            {"clip_norm", opt_.clip_norm}, {"box_jitter", opt_.box_jitter},
                            {"reference_dropout", opt_.reference_dropout}, {"seed", opt_.seed},
                            {"sigma", opt_.augmentation ? opt_.augmentation->sigma : -1.0},
                            {"frames", usable.size()}, {"data", frames_digest(usable)}};
        if constexpr (requires { est.signature(); }) j["model"] = est.signature();
        if (opt_.precision == nn::Precision::bf16) j["precision"] = "bf16";  // fp32 states keep their identity
        return j.dump();
    }

    // Where each frame of `order` stands in `original`.
    static std::vector<std::size_t> positions(const std::vector<const Frame*>& original,
                                              const std::vector<const Frame*>& order) {
        std::map<const Frame*, std::size_t> index;
        for (std::size_t i = 0; i < original.size(); ++i) index[original[i]] = i;
        std::vector<std::size_t> at;
        for (const Frame* f : order) at.push_back(index.at(f));
        return at;
    }

    void save_state(Estimator& est, const nn::AdamW& optimizer, const Rng& rng, std::int64_t iter,
                    const TrainReport& report, double seconds, const std::string& run,
                    const std::vector<const Frame*>& original, const std::vector<const Frame*>& order) const {
        io::SafeTensors st = io::collect_weights(est, "model");
        const nn::OptimizerState os = optimizer.state();
        const auto tensor = [](const Matrix& m) {
            return io::TensorData{"F32", {m.rows(), m.cols()}, std::vector<float>(m.data(), m.data() + m.size())};
        };
        for (const auto& slot : os.slots) {
            st.tensors["optimizer." + slot.name + ".exp_avg"] = tensor(slot.a);
            st.tensors["optimizer." + slot.name + ".exp_avg_sq"] = tensor(slot.b);
        }
        for (const auto& [name, value] : best_) st.tensors["best." + name] = tensor(value);
        const Rng::State rs = rng.state();
        nlohmann::json epochs = nlohmann::json::array();
        for (const EpochReport& e : report.epochs) {
            nlohmann::json je = {{"epoch", e.epoch}, {"train_loss", e.train_loss}, {"seconds", e.seconds}};
            if (e.val) je["val"] = *e.val;
            epochs.push_back(je);
        }
        const nlohmann::json state = {{"run", run},           {"iter", iter},
                                      {"optimizer_steps", os.steps},
                                      {"rng", rs.words},      {"rng_spare", rs.spare},
                                      {"rng_has_spare", rs.has_spare},
                                      {"best_epoch", report.best_epoch},
                                      {"best_abs_rel", std::isfinite(report.best_abs_rel) ? report.best_abs_rel : -1.0},
                                      {"seconds", seconds},   {"epochs", epochs},
                                      {"order", positions(original, order)}};
        st.metadata["r4d.trainer.state"] = state.dump();
        io::write_safetensors(opt_.resume, st);
    }

    void restore(Estimator& est, nn::AdamW& optimizer, Rng& rng, std::int64_t& iter, TrainReport& report,
                 double& seconds, const std::string& run, const std::vector<const Frame*>& original,
                 std::vector<const Frame*>& order) {
        const std::string where = opt_.resume.string();
        const io::SafeTensors st = io::read_safetensors(opt_.resume);
        const auto it = st.metadata.find("r4d.trainer.state");
        require(it != st.metadata.end(), where, "not a training state (no r4d.trainer.state metadata)");
        try {
            const auto state = nlohmann::json::parse(it->second);
            require(state.at("run").get<std::string>() == run, where,
                    "training state of another run (other options, frames or model): start without resuming to "
                    "replace it, or write to another output");
            io::load_weights(est, st.tensors, {.prefix = "model", .ignore = io::names_matching({"optimizer.", "best."})},
                             where);
            nn::OptimizerState os{state.at("optimizer_steps").get<std::int64_t>(), {}};
            est.visit_parameters([&](const std::string& name, nn::Parameter& p) {
                if (p.frozen) return;
                os.slots.push_back({name, p.value.rows(), p.value.cols(),
                                    state_matrix(st, where, "optimizer." + name + ".exp_avg", p, false),
                                    state_matrix(st, where, "optimizer." + name + ".exp_avg_sq", p, true)});
            });
            if (os.steps > 0) optimizer.set_state(std::move(os));
            const bool has_best = std::any_of(st.tensors.begin(), st.tensors.end(),
                                              [](const auto& t) { return t.first.starts_with("best."); });
            if (has_best)  // keep_best's weights so far
                est.visit_parameters([&](const std::string& name, nn::Parameter& p) {
                    best_.emplace_back(name, state_matrix(st, where, "best." + name, p, false));
                });
            rng.set_state({state.at("rng").get<std::array<std::uint64_t, 4>>(), state.at("rng_spare").get<double>(),
                           state.at("rng_has_spare").get<bool>()});
            const auto at = state.at("order").get<std::vector<std::size_t>>();
            require(at.size() == original.size(), where, "training state of ", at.size(), " frames, this run has ",
                    original.size());
            for (std::size_t i = 0; i < at.size(); ++i) {
                require(at[i] < original.size(), where, "frame order out of range");
                order[i] = original[at[i]];
            }
            iter = state.at("iter").get<std::int64_t>();
            seconds = state.at("seconds").get<double>();
            report.best_epoch = state.at("best_epoch").get<int>();
            if (const double b = state.at("best_abs_rel").get<double>(); b >= 0) report.best_abs_rel = b;
            for (const auto& je : state.at("epochs")) {
                EpochReport e{je.at("epoch").get<int>(), je.at("train_loss").get<double>(), std::nullopt,
                              je.at("seconds").get<double>()};
                if (je.contains("val")) e.val = je.at("val").get<eval::Metrics>();
                report.epochs.push_back(e);
            }
        } catch (const nlohmann::json::exception& e) {
            throw Error(where, std::string("malformed training state: ") + e.what());
        }
        require(static_cast<int>(report.epochs.size()) <= opt_.epochs, where, "training state has more epochs (",
                report.epochs.size(), ") than this run (", opt_.epochs, ")");
    }

    // A tensor of a training state, shaped as parameter p: present, of p's size and finite (with
    // `non_negative`, also >= 0: a second moment). A bad value would otherwise surface epochs later
    // as a non-finite activation naming neither the file nor the tensor.
    static Matrix state_matrix(const io::SafeTensors& st, const std::string& where, const std::string& tensor,
                               const nn::Parameter& p, bool non_negative) {
        const auto t = st.tensors.find(tensor);
        require(t != st.tensors.end(), where, tensor, ": missing");
        require(static_cast<Eigen::Index>(t->second.values.size()) == p.value.size(), where, tensor,
                ": has the wrong size");
        for (const float v : t->second.values)
            require(std::isfinite(v) && (!non_negative || v >= 0), where, tensor, ": value ", v,
                    non_negative ? " (a second moment must be finite and >= 0)" : " is not finite");
        return Matrix(Eigen::Map<const Matrix>(t->second.values.data(), p.value.rows(), p.value.cols()));
    }

    static double seconds_since(std::chrono::steady_clock::time_point t) {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    }
    static void shuffle(std::vector<const Frame*>& v, Rng& rng) {
        for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[rng.below(i)]);
    }
    // Points the batch at copies of its frames with jittered boxes and dropped references (the
    // copies share the frames' images: no pixel is copied).
    void perturb(std::vector<const Frame*>& batch, Rng& rng) {
        perturbed_.resize(batch.size());
        for (std::size_t i = 0; i < batch.size(); ++i) {
            Frame& f = perturbed_[i] = *batch[i];
            if (opt_.reference_dropout > 0)
                std::erase_if(f.references, [&](const Reference&) { return rng.uniform() < opt_.reference_dropout; });
            for (Target& t : f.targets) t.box = jitter_box(t.box, opt_.box_jitter, f.width, f.height, rng);
            for (Reference& r : f.references) r.box = jitter_box(r.box, opt_.box_jitter, f.width, f.height, rng);
            batch[i] = &f;
        }
    }
    // An epoch's batches of the shuffled frames: consecutive runs of at most batch_frames frames
    // of one image size (a backbone batch needs one). With several sizes the frames are grouped
    // by size first (keeping the shuffled order within a size) and the batches shuffled, so no
    // frame is left out; with one size this is plain chunking of the shuffled frames.
    std::vector<std::vector<const Frame*>> batches(std::vector<const Frame*>& frames, Rng& rng) const {
        const auto size_of = [](const Frame* f) { return std::pair{f->width, f->height}; };
        const bool one_size = std::all_of(frames.begin(), frames.end(),
                                          [&](const Frame* f) { return size_of(f) == size_of(frames.front()); });
        if (!one_size)
            std::stable_sort(frames.begin(), frames.end(),
                             [&](const Frame* a, const Frame* b) { return size_of(a) < size_of(b); });
        std::vector<std::vector<const Frame*>> out;
        for (const Frame* f : frames) {
            if (out.empty() || static_cast<int>(out.back().size()) >= opt_.batch_frames ||
                size_of(out.back().front()) != size_of(f))
                out.emplace_back();
            out.back().push_back(f);
        }
        if (!one_size)
            for (std::size_t i = out.size(); i > 1; --i) std::swap(out[i - 1], out[rng.below(i)]);
        return out;
    }
    std::size_t batch_count(std::vector<const Frame*> frames) const {
        Rng unused(0);
        return batches(frames, unused).size();
    }

    // One line a person can watch: epoch, step, loss, learning rate, ETA; on a terminal it is
    // redrawn in place, elsewhere one line per epoch.
    void show(int epoch, std::int64_t iter, std::int64_t total, double loss, double lr,
              std::chrono::steady_clock::time_point start, bool epoch_end, const eval::Metrics* val = nullptr) const {
        const bool tty = isatty(fileno(stderr)) != 0;
        if (opt_.progress == TrainerOptions::Progress::never || (!tty && !epoch_end)) return;
        const double elapsed = seconds_since(start);
        const double eta = iter > 0 ? elapsed * static_cast<double>(total - iter) / static_cast<double>(iter) : 0;
        std::fprintf(stderr, "%s%s%sepoch %d/%d  step %lld/%lld  loss %.4f  lr %.2e  ETA %.0fs", tty ? "\r\033[K" : "",
                     opt_.label.c_str(), opt_.label.empty() ? "" : "  ", epoch, opt_.epochs,
                     static_cast<long long>(iter), static_cast<long long>(total), loss, lr, eta);
        if (val) std::fprintf(stderr, "  val abs_rel %.4f  <10%% %.3f", val->abs_rel, val->lt10);
        if (epoch_end) std::fputc('\n', stderr);
        std::fflush(stderr);
    }

    // The parameters' values by name (the best epoch's, with keep_best).
    using Weights = std::vector<std::pair<std::string, Matrix>>;
    static Weights weights_of(Estimator& est) {
        Weights w;
        est.visit_parameters([&](const std::string& name, nn::Parameter& p) { w.emplace_back(name, p.value); });
        return w;
    }
    static void set_weights(Estimator& est, const Weights& w) {
        std::size_t i = 0;
        est.visit_parameters([&](const std::string& name, nn::Parameter& p) {
            require(i < w.size() && w[i].first == name, "train::Trainer", "best weights do not match '", name, "'");
            p.value = w[i++].second;
        });
    }

    TrainerOptions opt_;
    std::optional<io::FileLock> lock_;  // on <resume>.lock
    Weights best_;                       // keep_best: the best epoch's weights so far
    std::vector<Frame> perturbed_;       // the batch's perturbed copies (box_jitter, reference_dropout)
};

}  // namespace r4d::train

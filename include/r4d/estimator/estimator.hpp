#pragma once
// r4d::Estimator: the compile-time composition of an R4D estimator (see ARCHITECTURE.md).
//
//   using R4D = r4d::Estimator<
//       r4d::backbone::ResNet<18>,
//       r4d::nodes<r4d::RoiEmbedding<256>>,                              // target (and shared reference) nodes
//       r4d::edges<r4d::SharedReference, r4d::UnionEmbedding<256>, r4d::GeoDistance<64>>,
//       r4d::fusion::Attention<2>,                                       // fusion::Mean gives R4D-NA
//       r4d::heads<r4d::AbsoluteHead, r4d::RelativeHead>>;
//
// One batch of frames, end to end: graph (every target linked to its max_refs nearest
// references) -> backbone map -> node embeddings of targets (and references, once per frame) ->
// pair embedding [target | reference parts] per pair -> fusion over each target's pairs ->
// heads. The pair embeddings are nn::PairRows: the target and reference parts are gathered
// views of the node embeddings, never copied per pair, and the first layers of the attention and
// the relative head compute their target and reference terms once (see nn/pair_rows.hpp). The head input of a target is [target embedding | fused reference parts]; since fusion
// weights sum to 1 this equals the paper's weighted sum of whole pair embeddings, and a target
// without references gets zeros in the reference part: the target-only path, never a NaN.
#include <algorithm>
#include <cmath>
#include <concepts>
#include <filesystem>
#include <span>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "r4d/estimator/backbone.hpp"
#include "r4d/estimator/concepts.hpp"
#include "r4d/estimator/losses.hpp"
#include "r4d/features/reference_embedding.hpp"
#include "r4d/graph/graph.hpp"
#include "r4d/io/weights.hpp"
#include "r4d/nn/loss.hpp"

namespace r4d {

template <class... N>
struct nodes {};
template <class... E>
struct edges {};
template <class... H>
struct heads {};

struct EstimatorOptions {
    graph::GraphOptions graph{};                    // max_refs (50) and the reference selection rule
    double distance_scale = graph::default_distance_scale;  // metres per network unit
    double min_distance = 1.0;                      // predictions are clamped to at least this (metres)
    bool relative_inference = false;                // with both heads: predict d_ref + relative (R4D-Relative)
    std::uint64_t seed = 1;                         // initialisation
};

struct TargetPrediction {
    double distance = 0;               // metres
    std::vector<int> references;       // indices into the frame's references, in pair order
    std::vector<double> weights;       // fusion weight of each of those references
    std::vector<double> relative;      // d_target - d_ref per reference (with a relative head)
};

template <class Backbone, class Nodes, class Edges, class Fusion, class Heads>
class Estimator {
    static_assert(sizeof(Backbone) == 0,
                  "r4d::Estimator<Backbone, nodes<...>, edges<...>, Fusion, heads<...>>: wrong spelling");
};

template <class B, class... N, class... E, class F, class... H>
class Estimator<B, nodes<N...>, edges<E...>, F, heads<H...>> {
    static_assert(Backbone<B>, "r4d::Estimator: the first part does not satisfy r4d::Backbone");
    static_assert((NodeExtractor<N> && ...), "r4d::Estimator: a part of nodes<...> does not satisfy r4d::NodeExtractor");
    static_assert(((EdgeExtractor<E> || std::same_as<E, SharedReference>) && ...),
                  "r4d::Estimator: a part of edges<...> does not satisfy r4d::EdgeExtractor");
    static_assert(FusionPolicy<F>, "r4d::Estimator: the fusion part does not satisfy r4d::FusionPolicy");
    static_assert((DistanceHead<H> && ...), "r4d::Estimator: a part of heads<...> does not satisfy r4d::DistanceHead");
    static_assert(sizeof...(N) >= 1, "r4d::Estimator: nodes<...> needs at least one NodeExtractor");

    static constexpr bool shares_references = (std::same_as<E, SharedReference> || ...);
    static constexpr bool has_pairs = sizeof...(E) > 0;
    static constexpr int absolute_heads = ((H::on_pairs ? 0 : 1) + ... + 0);
    static constexpr int relative_heads = ((H::on_pairs ? 1 : 0) + ... + 0);
    static_assert(absolute_heads <= 1 && relative_heads <= 1, "r4d::Estimator: at most one head of each kind");
    static_assert(absolute_heads + relative_heads >= 1, "r4d::Estimator: heads<...> needs a head");
    static_assert(absolute_heads == 1 || has_pairs, "r4d::Estimator: a relative-only estimator needs edges");

public:
    static constexpr bool has_absolute_head = absolute_heads == 1;
    static constexpr bool has_relative_head = relative_heads == 1;

    // The composition as a string: recorded in weight files, checked on load.
    std::string signature() {
        const auto list = [](const char* name, std::initializer_list<std::string> parts) {
            std::string s = std::string(name) + "<";
            bool first = true;
            for (const auto& p : parts) s += (first ? "" : ",") + p, first = false;
            return s + ">";
        };
        return "Estimator<" + backbone_.signature() + "," +
               std::apply([&](auto&... n) { return list("nodes", {n.signature()...}); }, nodes_) + "," +
               std::apply([&](auto&... e) { return list("edges", {e.signature()...}); }, edges_) + "," +
               fusion_.signature() + "," +
               std::apply([&](auto&... h) { return list("heads", {h.signature()...}); }, heads_) + ">";
    }

    explicit Estimator(EstimatorOptions options = {}, B backbone = B{}) : opt_(options), backbone_(std::move(backbone)) {
        require(opt_.distance_scale > 0 && std::isfinite(opt_.distance_scale), "Estimator",
                "distance_scale must be positive");
        Rng rng(opt_.seed);
        backbone_.setup(SetupInfo{}, rng);
        const SetupInfo info{B::has_features ? backbone_.out_channels() : 0, B::has_features ? backbone_.stride() : 1,
                             opt_.distance_scale};
        std::apply([&](auto&... n) { (n.setup(info, rng), ...); }, nodes_);
        std::apply([&](auto&... e) { (e.setup(info, rng), ...); }, edges_);
        fusion_.setup(info, rng);
        node_width_ = 0;
        std::apply([&](auto&... n) { ((node_width_ += n.dim()), ...); }, nodes_);
        ref_width_ = 0;
        std::apply([&](auto&... e) { ((ref_width_ += edge_dim(e)), ...); }, edges_);
        // Fusion and heads read [target | reference parts]: both the pair and the head input.
        if constexpr (requires { fusion_.setup_pairs(Eigen::Index{}, rng); })
            fusion_.setup_pairs(node_width_ + ref_width_, rng);
        std::apply([&](auto&... h) { (h.setup_input(node_width_ + ref_width_, rng), ...); }, heads_);
    }

    const EstimatorOptions& options() const { return opt_; }
    EstimatorOptions& options() { return opt_; }
    B& backbone() { return backbone_; }

    // Parameters under stable dotted names: backbone.*, nodes.<i>.*, edges.<i>.*, fusion.*,
    // heads.absolute.* / heads.relative.*.
    template <class Fn>
    void visit_parameters(Fn&& f, const std::string& prefix = "") {
        backbone_.visit_parameters(f, nn::join(prefix, "backbone"));
        visit_indexed(nodes_, f, nn::join(prefix, "nodes"));
        visit_indexed(edges_, f, nn::join(prefix, "edges"));
        fusion_.visit_parameters(f, nn::join(prefix, "fusion"));
        std::apply([&](auto&... h) {
            (h.visit_parameters(f, nn::join(prefix, std::remove_cvref_t<decltype(h)>::on_pairs ? "heads.relative"
                                                                                               : "heads.absolute")),
             ...);
        }, heads_);
    }

    // Runs the forward products of every part that offers it (the ROI FCs: RoiEmbedding,
    // UnionEmbedding) at precision p; bf16 needs AVX512_BF16 (built and at run time). Returns
    // bf16 if any part took it. Call again after changing the weights; backward stays fp32.
    nn::Precision set_weight_precision(nn::Precision p) {
        bool any = false;
        const auto set = [&](auto& c) {
            if constexpr (requires { c.set_weight_precision(p); }) any |= c.set_weight_precision(p) == nn::Precision::bf16;
        };
        std::apply([&](auto&... n) { (set(n), ...); }, nodes_);
        std::apply([&](auto&... e) { (set(e), ...); }, edges_);
        return any ? nn::Precision::bf16 : nn::Precision::fp32;
    }

    void train(bool on) {
        training_ = on;
        backbone_.train(on);
    }

    // ---- inference -------------------------------------------------------------------------
    std::vector<TargetPrediction> predict(const Frame& frame) {
        const Frame* p = &frame;
        return std::move(predict(std::span<const Frame* const>(&p, 1)).front());
    }

    // One result per frame, one TargetPrediction per target of that frame, in order. Frames run
    // as one batch (with a backbone they must share one image size).
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame* const> frames) {
        const bool was_training = training_;
        if (was_training) train(false);
        forward(frames, {}, false);
        // Only the results allocate (each vector once, at its final size): the forward pass
        // reuses its buffers from the last call of the same size.
        std::vector<std::vector<TargetPrediction>> out(frames.size());
        for (std::size_t f = 0; f < frames.size(); ++f) out[f].reserve(frames[f]->targets.size());
        const auto& g = graph_;
        int ref_base = 0, frames_before = 0;  // the graph numbers references across the batch, results per frame
        for (int t = 0; t < g.targets(); ++t) {
            TargetPrediction p;
            const int fi = g.target_frame[t];  // non-decreasing: targets are in frame order
            for (; frames_before < fi; ++frames_before) ref_base += static_cast<int>(frames[frames_before]->references.size());
            const double raw = predicted_distance(t);
            require(std::isfinite(raw), "Estimator::predict", "non-finite prediction for target ", t, " of frame '",
                    frames[fi]->id, "'");
            p.distance = std::max(opt_.min_distance, raw);
            const auto n = static_cast<std::size_t>(g.pairs_of(t));
            p.references.reserve(n);
            p.weights.reserve(n);
            if constexpr (has_relative_head) p.relative.reserve(n);
            for (int q = g.pair_offsets[t]; q < g.pair_offsets[t + 1]; ++q) {
                p.references.push_back(g.pair_ref[q] - ref_base);
                p.weights.push_back(pair_weight(q));
                if constexpr (has_relative_head) p.relative.push_back(relative_out()(q, 0) * opt_.distance_scale);
            }
            out[static_cast<std::size_t>(fi)].push_back(std::move(p));
        }
        if (was_training) train(true);
        return out;
    }

    // ---- training --------------------------------------------------------------------------
    // Forward and backward over a batch: accumulates parameter gradients (call nn::zero_grad
    // before and an optimiser after). `offsets` is the distance augmentation, one per target of
    // the batch in order (empty: none): added to the target's label and to every reference
    // distance that target sees. Every target needs a ground-truth distance.
    StepLosses train_step(std::span<const Frame* const> frames, std::span<const double> offsets = {},
                          const LossWeights& w = {}) {
        if (!training_) train(true);
        forward(frames, offsets, true);
        const auto& g = graph_;
        const int T = g.targets(), P = g.pairs();
        StepLosses losses;
        losses.targets = T;
        losses.pairs = P;
        if (T == 0) return losses;
        // Labels in network units.
        Matrix label(T, 1);
        {
            int t = 0;
            for (const Frame* f : frames)
                for (const Target& target : f->targets) {
                    require(target.distance && std::isfinite(*target.distance), "Estimator::train_step",
                            "target ", t, " of frame '", f->id, "' has no finite ground-truth distance");
                    label(t, 0) = static_cast<float>((*target.distance + (offsets.empty() ? 0.0 : offsets[t])) /
                                                     opt_.distance_scale);
                    ++t;
                }
        }
        d_head_in_.setZero(T, node_width_ + ref_width_);
        if (P > 0) d_pairs_.reset(pair_rows_);
        if constexpr (has_absolute_head) {
            nn::SmoothL1Loss loss(static_cast<float>(w.beta));
            losses.absolute = loss.forward(absolute_out(), label);
            d_head_in_ = absolute_head().backward(loss.grad() * static_cast<float>(w.absolute));
        }
        if constexpr (has_relative_head) {
            if (P > 0) {
                Matrix rel_label(P, 1);
                for (int q = 0; q < P; ++q)
                    rel_label(q, 0) = label(g.pair_target[q], 0) -
                                      static_cast<float>(g.pair_ref_distance[q] / opt_.distance_scale);
                nn::SmoothL1Loss loss(static_cast<float>(w.beta));
                losses.relative = loss.forward(relative_out(), rel_label);
                relative_head().backward(loss.grad() * static_cast<float>(w.relative), d_pairs_);
            }
        }
        losses.total = w.absolute * losses.absolute + w.relative * losses.relative;
        backward();
        return losses;
    }

    // ---- weight files ----------------------------------------------------------------------
    void save(const std::filesystem::path& path) {
        io::save_weights(*this, path, {{"r4d.signature", signature()}});
    }
    void load(const std::filesystem::path& path) {
        const auto file = io::read_safetensors(path);
        const auto it = file.metadata.find("r4d.signature");
        require(it != file.metadata.end(), path.string(), "not an r4d estimator file (no r4d.signature metadata)");
        require(it->second == signature(), path.string(), "weights of another composition: the file holds ", it->second,
                ", this estimator is ", signature());
        io::load_weights(*this, file, {}, path.string());
    }

    // The graph of the last forward (for inspection: attention pictures, tests).
    const graph::Graph& last_graph() const { return graph_; }

private:
    template <class X>
    Eigen::Index edge_dim(X& e) const {
        if constexpr (std::same_as<X, SharedReference>)
            return node_width_;  // the reference's node embedding
        else
            return e.dim();
    }
    // Calls f(edge, its block in pair_rows_) for every edge part, in order (block 0: the target).
    template <class Fn>
    void for_each_edge_part(Fn&& f) {
        std::size_t block = 1;
        std::apply([&](auto&... e) { (f(e, block++), ...); }, edges_);
    }
    template <class Tuple, class Fn>
    static void visit_indexed(Tuple& t, Fn& f, const std::string& prefix) {
        int i = 0;
        std::apply([&](auto&... c) { ((c.visit_parameters(f, nn::join(prefix, std::to_string(i++)))), ...); }, t);
    }

    auto& absolute_head() { return std::get<absolute_index()>(heads_); }
    auto& relative_head() { return std::get<relative_index()>(heads_); }
    static constexpr std::size_t absolute_index() {
        std::size_t i = 0, found = 0;
        ((H::on_pairs ? ++i : (found = i++)), ...);
        return found;
    }
    static constexpr std::size_t relative_index() {
        std::size_t i = 0, found = 0;
        ((H::on_pairs ? (found = i++) : ++i), ...);
        return found;
    }
    const Matrix& absolute_out() const { return *absolute_out_; }
    const Matrix& relative_out() const { return *relative_out_; }

    double pair_weight(int q) const {
        if constexpr (has_pairs) return fusion_.weights()(q, 0);
        return 0.0;
    }
    double predicted_distance(int t) const {
        const auto& g = graph_;
        const bool relative = !has_absolute_head || (has_relative_head && opt_.relative_inference);
        if (!relative) return absolute_out()(t, 0) * opt_.distance_scale;
        if constexpr (has_relative_head) {
            require(g.pairs_of(t) > 0, "Estimator::predict",
                    "a relative-distance estimator needs at least one reference per target; target ", t, " has none");
            double d = 0;
            for (int q = g.pair_offsets[t]; q < g.pair_offsets[t + 1]; ++q)
                d += pair_weight(q) * (g.pair_ref_distance[q] + relative_out()(q, 0) * opt_.distance_scale);
            return d;
        }
        return 0.0;
    }

    // Image batch {N, H, W, Cin}: RGB, plus the sparse depth (metres / distance scale) as a 4th channel.
    void stack_images(std::span<const Frame* const> frames) {
        const int cin = backbone_.in_channels();
        const Frame& f0 = *frames.front();
        require(f0.image.has_value(), "Estimator", "frame '", f0.id, "' has no image but the backbone needs one");
        input_.resize({frames.size(), static_cast<std::size_t>(f0.height), static_cast<std::size_t>(f0.width),
                       static_cast<std::size_t>(cin)});
        for (std::size_t n = 0; n < frames.size(); ++n) {
            const Frame& f = *frames[n];
            require(f.image.has_value(), "Estimator", "frame '", f.id, "' has no image but the backbone needs one");
            require(f.width == f0.width && f.height == f0.height, "Estimator", "frames of one batch need one image size: '",
                    f.id, "' is ", f.width, " x ", f.height, ", '", f0.id, "' is ", f0.width, " x ", f0.height);
            require(cin == 3 || f.depth.has_value(), "Estimator", "frame '", f.id, "' has no depth image but the ",
                    cin, "-channel backbone needs one");
            const Image& img = *f.image;
            require(img.shape()[2] >= 3, "Estimator", "frame '", f.id, "': image needs 3 channels");
            if (cin == 3 && img.shape()[2] == 3) {  // same layout: one contiguous copy, not per-element indexing
                std::copy(img.data(), img.data() + img.size(), input_.data() + n * img.size());
                continue;
            }
            for (int y = 0; y < f.height; ++y)
                for (int x = 0; x < f.width; ++x) {
                    for (int c = 0; c < 3; ++c) input_(n, y, x, c) = img(y, x, c);
                    if (cin == 4) input_(n, y, x, 3) = (*f.depth)(y, x, 0) / static_cast<float>(opt_.distance_scale);
                }
        }
    }

    void forward(std::span<const Frame* const> frames, std::span<const double> offsets, bool training) {
        graph::GraphOptions gopt = opt_.graph;
        if constexpr (!has_pairs) gopt.max_refs = 0;
        graph::build(frames, gopt, offsets, graph_);
        const auto& g = graph_;
        const int T = g.targets();
        features_ = nullptr;
        if (T == 0) return;  // nothing to estimate (and no blocks of empty matrices)
        if constexpr (B::has_features) {
            if (T > 0) {
                stack_images(frames);
                features_ = &backbone_.forward(input_);
                if (training) feature_grad_ = xt::zeros<float>(features_->shape());
            }
        }
        Context ctx = context(training);

        // Node embeddings of targets, and of references when shared: one batched call each.
        boxes_.assign(g.target_box.begin(), g.target_box.end());
        box_frames_.assign(g.target_frame.begin(), g.target_frame.end());
        box_classes_.assign(g.target_class.begin(), g.target_class.end());
        if constexpr (shares_references) {
            boxes_.insert(boxes_.end(), g.ref_box.begin(), g.ref_box.end());
            box_frames_.insert(box_frames_.end(), g.ref_frame.begin(), g.ref_frame.end());
            box_classes_.insert(box_classes_.end(), g.ref_class.begin(), g.ref_class.end());
        }
        const NodeBoxes node_boxes{boxes_, box_frames_, box_classes_};
        node_emb_.resize(static_cast<Eigen::Index>(boxes_.size()), node_width_);
        {
            Eigen::Index col = 0;
            std::apply([&](auto&... n) {
                ((node_emb_.middleCols(col, n.dim()) = n.forward(ctx, node_boxes), col += n.dim()), ...);
            }, nodes_);
        }
        const auto target_emb = node_emb_.topRows(T);

        // Pair embeddings [target | reference parts], fusion and heads (a batch without pairs
        // gives every target zeros in the reference part).
        const int P = g.pairs();
        head_in_.setZero(T, node_width_ + ref_width_);
        head_in_.leftCols(node_width_) = target_emb;
        if constexpr (has_pairs) {
            if (P > 0) {
                pair_rows_.reset(P);
                pair_rows_.add_gathered(target_emb, g.pair_target);
                for_each_edge_part([&](auto& e, std::size_t) {
                    using X = std::remove_cvref_t<decltype(e)>;
                    if constexpr (std::same_as<X, SharedReference>)
                        pair_rows_.add_gathered(node_emb_.bottomRows(g.references()), g.pair_ref);
                    else if constexpr (per_reference<X>())
                        pair_rows_.add_gathered(e.forward(ctx), g.pair_ref);
                    else
                        pair_rows_.add_dense(e.forward(ctx));
                });
                sets_.assign(g.pair_offsets.begin(), g.pair_offsets.end());
                head_in_.rightCols(ref_width_) = fusion_.forward(pair_rows_, sets_).rightCols(ref_width_);
            }
        }
        std::apply([&](auto&... h) {
            (([&] {
                 if constexpr (std::remove_cvref_t<decltype(h)>::on_pairs) {
                     if (P > 0) relative_out_ = &h.forward(pair_rows_);
                 } else {
                     absolute_out_ = &h.forward(head_in_);
                 }
             }()),
             ...);
        }, heads_);
    }

    Context context(bool training) {
        Context ctx{graph_};
        ctx.features = features_;
        ctx.feature_grad = (training && features_) ? &feature_grad_ : nullptr;
        ctx.spatial_scale = B::has_features ? 1.0f / static_cast<float>(backbone_.stride()) : 1.0f;
        ctx.distance_scale = opt_.distance_scale;
        ctx.training = training;
        return ctx;
    }

    // Backward from d_head_in_ (absolute head) and d_pairs_ (relative head, already added).
    void backward() {
        const auto& g = graph_;
        const int T = g.targets(), P = g.pairs();
        Context ctx = context(true);
        d_node_emb_.setZero(node_emb_.rows(), node_width_);
        d_node_emb_.topRows(T) = d_head_in_.leftCols(node_width_);
        if constexpr (has_pairs) {
            if (P > 0) {
                d_fused_.setZero(T, node_width_ + ref_width_);
                d_fused_.rightCols(ref_width_) = d_head_in_.rightCols(ref_width_);
                fusion_.backward(d_fused_, d_pairs_);
                d_node_emb_.topRows(T) += d_pairs_[0];
                for_each_edge_part([&](auto& e, std::size_t block) {
                    if constexpr (std::same_as<std::remove_cvref_t<decltype(e)>, SharedReference>)
                        d_node_emb_.bottomRows(g.references()) += d_pairs_[block];
                    else
                        e.backward(ctx, d_pairs_[block]);
                });
            }
        }
        {
            Eigen::Index col = 0;
            std::apply([&](auto&... n) {
                ((n.backward(ctx, Matrix(d_node_emb_.middleCols(col, n.dim()))), col += n.dim()), ...);
            }, nodes_);
        }
        if constexpr (B::has_features)
            if (features_) backbone_.backward(feature_grad_);
    }

    EstimatorOptions opt_;
    B backbone_;
    std::tuple<N...> nodes_;
    std::tuple<E...> edges_;
    F fusion_;
    std::tuple<H...> heads_;
    Eigen::Index node_width_ = 0, ref_width_ = 0;
    bool training_ = false;

    // Per-batch state, kept across calls (allocated once, reused).
    graph::Graph graph_;
    Tensor4 input_, feature_grad_;
    const Tensor4* features_ = nullptr;
    std::vector<Box2D> boxes_;
    std::vector<int> box_frames_, box_classes_;
    nn::Sets sets_;
    nn::PairRows pair_rows_;
    nn::PairGrads d_pairs_;
    Matrix node_emb_, head_in_, d_head_in_, d_fused_, d_node_emb_;
    const Matrix* absolute_out_ = nullptr;
    const Matrix* relative_out_ = nullptr;
};

}  // namespace r4d

#pragma once
// r4d::Estimator: the compile-time composition of an R4D estimator (see ARCHITECTURE.md).
//
//   using R4D = r4d::Estimator<
//       r4d::backbone::ResNet<18>,
//       r4d::nodes<r4d::RoiEmbedding<256>>,                              // target (and shared reference) nodes
//       r4d::edges<r4d::SharedReference, r4d::UnionEmbedding<256>, r4d::GeoDistance<64>>,
//       r4d::fusion::Attention<2>,                                       // fusion::Mean gives R4D-NA
//       r4d::heads<r4d::AbsoluteHead, r4d::RelativeHead>>;             // the first head predicts
//
// The composition only: it loops over its parts through the contracts of model/ and knows no
// kind of edge or head by name.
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
#include <string_view>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "r4d/estimator/parity_sample.hpp"
#include "r4d/graph/graph.hpp"
#include "r4d/io/weights.hpp"
#include "r4d/model/concepts.hpp"
#include "r4d/nn/threads.hpp"

namespace r4d {

// A model file's table of reference kinds (names by number, JSON), written by save, checked by load.
inline constexpr const char* reference_kinds_key = "r4d.reference_kinds";

namespace detail {
// Objects kept for reuse by concurrent callers: lease() hands out one (a new one when none is
// free) and takes it back when the lease ends. A copy of the owner starts with an empty pool.
template <class T>
class Pool {
public:
    Pool() = default;
    Pool(const Pool&) {}
    Pool& operator=(const Pool&) { return *this; }

    class Lease {
    public:
        Lease(Pool& pool, std::unique_ptr<T> item) : pool_(pool), item_(std::move(item)) {}
        Lease(const Lease&) = delete;
        Lease& operator=(const Lease&) = delete;
        ~Lease() { pool_.give_back(std::move(item_)); }
        T& operator*() const { return *item_; }

    private:
        Pool& pool_;
        std::unique_ptr<T> item_;
    };

    Lease lease() {
        std::unique_ptr<T> item;
        {
            const std::lock_guard lock(mutex_);
            if (!free_.empty()) {
                item = std::move(free_.back());
                free_.pop_back();
            }
        }
        return Lease(*this, item ? std::move(item) : std::make_unique<T>());
    }

private:
    void give_back(std::unique_ptr<T> item) noexcept {
        try {
            const std::lock_guard lock(mutex_);
            free_.push_back(std::move(item));
        } catch (...) {  // no room to keep it: the next lease makes a new one
        }
    }

    std::mutex mutex_;
    std::vector<std::unique_ptr<T>> free_;
};
}  // namespace detail

template <class... N>
struct nodes {};
template <class... E>
struct edges {};
template <class... H>
struct heads {};

// What an estimator is made with. Two kinds of setting:
//   run time (graph, min_distance, threads): read by every call; an estimator changes them
//     through set_graph, set_min_distance and set_threads;
//   construction (distance_scale, freeze_backbone, seed): they shape the parts' setup, the
//     initial weights and which parameters train, so they are fixed once the estimator exists.
// options() reads both, const.
struct EstimatorOptions {
    graph::GraphOptions graph{};                    // run time: max_refs (50) and the reference selection rule
    double distance_scale = graph::default_distance_scale;  // construction: metres per network unit
    double min_distance = 1.0;                      // run time: predictions are clamped to at least this (metres)
    int threads = 0;                                // run time: of each predict / train_step call; 0: the caller's (nn/threads.hpp)
    // Construction: training leaves the backbone as it is: evaluation mode (BatchNorm statistics
    // kept), no gradient into it, its parameters frozen for the optimiser. For a trunk trained
    // elsewhere, and the frozen-trunk ablation.
    bool freeze_backbone = false;
    std::uint64_t seed = 1;                         // construction: initialisation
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
    static_assert((EdgeExtractor<E> && ...), "r4d::Estimator: a part of edges<...> does not satisfy r4d::EdgeExtractor");
    static_assert(FusionPolicy<F>, "r4d::Estimator: the fusion part does not satisfy r4d::FusionPolicy");
    static_assert((DistanceHead<H> && ...), "r4d::Estimator: a part of heads<...> does not satisfy r4d::DistanceHead");
    static_assert(sizeof...(N) >= 1, "r4d::Estimator: nodes<...> needs at least one NodeExtractor");
    static_assert(sizeof...(H) >= 1, "r4d::Estimator: heads<...> needs a head (the first one predicts the distance)");
    static constexpr bool distinct_head_names() {
        constexpr std::string_view names[] = {H::name...};
        for (std::size_t i = 0; i < sizeof...(H); ++i)
            for (std::size_t j = 0; j < i; ++j)
                if (names[i] == names[j]) return false;
        return true;
    }
    static_assert(distinct_head_names(), "r4d::Estimator: two heads of heads<...> share a name (their parameters would collide)");

    static constexpr bool has_pairs = sizeof...(E) > 0;
    // Whether an edge reads the references' node rows: the node extractors then embed the
    // references too, in the targets' batched call.
    static constexpr bool embeds_references = ((E::rows == EdgeRows::per_reference_from_nodes) || ...);

public:
    // The composition as a string: recorded in weight files, checked on load.
    std::string signature() const {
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

    // One setup call per part, in composition order; SetupInfo grows with what each stage fixes.
    explicit Estimator(EstimatorOptions options = {}, B backbone = B{});
    ~Estimator();

    const EstimatorOptions& options() const { return opt_; }
    // The run-time options (EstimatorOptions); not while another thread predicts with this estimator.
    void set_graph(const graph::GraphOptions& g) { opt_.graph = g; }  // checked by the next call's graph
    void set_min_distance(double metres) { opt_.min_distance = metres; }
    void set_threads(int n) {
        require(n >= 0, "Estimator::set_threads", "threads must be >= 0 (0: the caller's), got ", n);
        opt_.threads = n;
    }
    B& backbone() { return backbone_; }

    // Parameters under stable dotted names: backbone.*, nodes.<i>.*, edges.<i>.*, fusion.*,
    // heads.<name>.* (heads.absolute, heads.relative).
    template <class Fn>
    void visit_parameters(Fn&& f, const std::string& prefix = "") {
        backbone_.visit_parameters(f, nn::join(prefix, "backbone"));
        visit_indexed(nodes_, f, nn::join(prefix, "nodes"));
        visit_indexed(edges_, f, nn::join(prefix, "edges"));
        fusion_.visit_parameters(f, nn::join(prefix, "fusion"));
        std::apply([&](auto&... h) {
            (h.visit_parameters(f, nn::join(prefix, "heads." + std::string(std::remove_cvref_t<decltype(h)>::name))),
             ...);
        }, heads_);
    }

    // Inference precision and engine: with Precision::bf16 the backbone's convolutions (oneDNN,
    // BatchNorm folded, AMX or AVX512_BF16) and the ROI FCs (RoiEmbedding, UnionEmbedding) run in
    // bf16; with Engine::onednn and fp32 the backbone runs oneDNN's fp32 convolutions (BatchNorm
    // folded), equal to r4d's own code (Engine::reference, the fallback) to float rounding. The
    // default is the fastest exact path: fp32 on nn::fastest_exact_engine(), oneDNN where built in.
    // Weights are converted here, at construction and again after load() and train(false), so a
    // change through the estimator is never stale (a change made to the parameters directly shows
    // after calling this again); training itself runs set_training_engine's code. Parts the build
    // or the CPU cannot run in bf16 stay fp32. Returns bf16 if any part took it.
    nn::Precision set_weight_precision(nn::Precision p, nn::Engine e = nn::fastest_exact_engine()) {
        inference_ = {p, e};
        return apply_inference();
    }
    nn::Precision weight_precision() const { return precision_in_effect_; }
    // The code the backbone infers on now (Engine::reference without a CNN backbone).
    nn::Engine inference_engine() const { return backbone_engine(); }

    // Sets the calibration of every head that predicts a spread (LaplaceHead): the post-hoc
    // calibration (eval::fit_spread_calibration; {} is the identity). Returns false when no head
    // has a spread.
    bool calibrate_spread(const SpreadCalibration& c) {
        bool any = false;
        std::apply([&](auto&... h) {
            ([&] {
                if constexpr (requires { h.calibrate_spread(c); }) h.calibrate_spread(c), any = true;
            }(), ...);
        }, heads_);
        return any;
    }

    void train(bool on) {
        training_ = on;
        backbone_.train(on);
        if (on) {  // training runs fp32; train(false) converts the trained weights again
            if (precision_in_effect_ == nn::Precision::bf16 || inference_.engine != nn::Engine::reference)
                apply_inference({nn::Precision::fp32, nn::Engine::reference});
        } else {
            apply_inference();
        }
    }

    // The code a trunk trains with (its convolutions' forward and backward: cnn::Conv2d::set_engine),
    // in fp32 or bf16. Returns false when no part has a choice (no CNN backbone).
    bool set_training_engine(nn::Engine e, nn::Precision p = nn::Precision::fp32) {
        if constexpr (requires { backbone_.set_training_engine(e, p); }) {
            backbone_.set_training_engine(e, p);
            return true;
        } else {
            return false;
        }
    }

    // ---- inference -------------------------------------------------------------------------
    // The buffers of one predict call: the graph, the image batch, every part's scratch and the
    // embeddings. predict(frames) takes one from the estimator's pool (one per concurrent call,
    // kept for the next), or the caller gives one (one per thread; after a first call on a batch
    // of the same size, predict then allocates only its results).
    class Workspace {
    public:
        const graph::Graph& graph() const { return graph_; }  // of the last call (attention pictures, tests)

    private:
        friend class Estimator;
        graph::Graph graph_;
        Tensor4 input_;
        typename B::Scratch backbone_;
        std::vector<Box2D> boxes_;
        std::vector<int> box_frames_, box_classes_;
        std::tuple<typename N::Scratch...> nodes_;
        std::tuple<typename E::Scratch...> edges_;
        typename F::Scratch fusion_;
        std::tuple<typename H::Scratch...> heads_;
        nn::Sets sets_;
        nn::PairRows pair_rows_;
        Matrix node_emb_, ref_nodes_, head_in_, weights_;
        std::vector<const Frame*> frames_;  // predict(span<const Frame>)'s batch
    };

    std::vector<TargetPrediction> predict(const Frame& frame) const {
        const Frame* p = &frame;
        return std::move(predict(std::span<const Frame* const>(&p, 1)).front());
    }

    // One result per frame, one TargetPrediction per target of that frame, in order. Frames run
    // as one batch (with a backbone they must share one image size). The distance is the first
    // head's; every head adds its per-target outputs. Const and thread-safe: any number of threads
    // may predict with one estimator at once (while none trains it or changes its weights).
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame> frames) const {
        const auto lease = pool_.lease();
        return predict(frames, *lease);
    }
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame> frames, Workspace& ws) const {
        ws.frames_.clear();
        for (const Frame& f : frames) ws.frames_.push_back(&f);
        return predict(std::span<const Frame* const>(ws.frames_), ws);
    }
    // The same over frames held elsewhere (a shuffled or filtered batch: Trainer, eval::evaluate).
    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame* const> frames) const {
        const auto lease = pool_.lease();
        return predict(frames, *lease);
    }

    std::vector<std::vector<TargetPrediction>> predict(std::span<const Frame* const> frames, Workspace& ws) const;

    // ---- training --------------------------------------------------------------------------
    // Forward and backward over a batch: accumulates parameter gradients (call nn::zero_grad
    // before and an optimiser after). `offsets` is the distance augmentation, one per target of
    // the batch in order (empty: none): added to the target's label and to every reference
    // distance that target sees. Every target needs a ground-truth distance.
    StepLosses train_step(std::span<const Frame* const> frames, std::span<const double> offsets = {},
                          const LossWeights& w = {});

    // ---- weight files ----------------------------------------------------------------------
    // `metadata`: the caller's own string entries (models::save records the model's name, its
    // data options and provenance, models/model_file.hpp); "r4d.signature" is the estimator's.
    // Entries of the file last loaded (metadata()) that `metadata` does not set are written
    // back: a loaded model saved again keeps its name and data options. The file also holds
    // the parity sample (estimator/parity_sample.hpp): a small frame and this estimator's
    // predictions for it, which load checks.
    void save(const std::filesystem::path& path, std::map<std::string, std::string> metadata = {});

    // Loads a file `save` (or the PyTorch mirror's export) wrote: the signature must be this
    // estimator's, every parameter must fit (io::load_weights), and, unless `check` is off, the
    // file's parity sample must come out as it did when the file was written (tolerances in
    // parity_sample.hpp). A refused file leaves the estimator as it was. A file without a sample
    // (written before r4d stored one) loads, with a note in the report. Turning the check off
    // saves one small predict and a copy of the weights (kept to undo a refused file).
    struct LoadReport {
        bool sample_checked = false;
        double sample_difference = 0;  // the sample's largest difference, as a fraction of its tolerance
        std::string note;              // why the sample was not checked; empty when it was
    };
    enum class SampleCheck { on, off };
    LoadReport load(const std::filesystem::path& path, SampleCheck check = SampleCheck::on);
    // The caller's metadata of the file last loaded (all but the estimator's own r4d.signature,
    // r4d.format, r4d.sample and r4d.reference_kinds entries); empty before a load.
    const std::map<std::string, std::string>& metadata() const { return kept_metadata_; }

private:
    LoadReport load_file(const io::SafeTensors& file, const std::filesystem::path& path, SampleCheck check) {
        const auto it = file.metadata.find("r4d.signature");
        require(it != file.metadata.end(), path.string(), "not an r4d estimator file (no r4d.signature metadata)");
        require(it->second == signature(), path.string(), "weights of another composition: the file holds ", it->second,
                ", this estimator is ", signature());
        // The reference kinds by number as the model saw them (files before r4d recorded them: none).
        if (const auto kinds = file.metadata.find(reference_kinds_key); kinds != file.metadata.end()) {
            std::vector<std::string> names;
            try {
                names = nlohmann::json::parse(kinds->second).get<std::vector<std::string>>();
            } catch (const nlohmann::json::exception& e) {
                throw Error(path.string(), std::string("bad ") + reference_kinds_key + " metadata: " + e.what());
            }
            require_reference_kinds(names, path.string());
        }
        const io::LoadOptions options{.prefix = "", .ignore = io::names_matching({std::string(sample::image_key),
                                                                    std::string(sample::depth_key)})};
        if (check == SampleCheck::off) {
            io::load_weights(*this, file, options, path.string());
            apply_inference();
            return {false, 0, "the parity sample was not checked (SampleCheck::off)"};
        }
        const auto stored = sample::read(file);
        if (!stored) {
            io::load_weights(*this, file, options, path.string());
            apply_inference();
            return {false, 0, path.string() + " has no parity sample (written before r4d stored one): its outputs were not checked"};
        }
        require(!B::has_features || stored->frame.image, path.string(), "the parity sample has no image, but this estimator's backbone needs one");
        const io::SafeTensors before = io::collect_weights(*this);
        io::load_weights(*this, file, options, path.string());
        // The sample is checked in fp32 with r4d's own code: its tolerance is fp32's.
        const Inference chosen = inference_;
        apply_inference({nn::Precision::fp32, nn::Engine::reference});
        sample::Difference d;
        std::string refusal;
        try {
            d = sample::compare(predict(stored->frame), stored->predictions);
            if (!(d.ratio <= 1))
                refusal = r4d::detail::concat(
                    "the weights do not reproduce the file's parity sample: the largest difference is ", d.value,
                    d.relative ? " (relative" : " (absolute", "; tolerance ", sample::tolerance, ") in ", d.where,
                    "; the file's values are not those it was saved with, or this build computes differently");
        } catch (const Error& e) {
            refusal = std::string("the parity sample could not be run: ") + e.what();
        }
        if (!refusal.empty())  // the estimator keeps the weights it had
            io::load_weights(*this, before, {}, "the estimator's weights before loading");
        inference_ = chosen;
        apply_inference();
        if (!refusal.empty()) throw Error(path.string(), refusal);
        return {true, d.ratio, ""};
    }

    struct Inference {
        nn::Precision precision = nn::Precision::fp32;
        nn::Engine engine = nn::fastest_exact_engine();
    };
    // Converts the weights for inference setting i (every part that offers set_weight_precision).
    nn::Precision apply_inference(Inference i) {
        bool any = false;
        const auto set = [&](auto& c) {
            if constexpr (requires { c.set_weight_precision(i.precision); })
                any |= c.set_weight_precision(i.precision) == nn::Precision::bf16;
        };
        if constexpr (requires { backbone_.set_weight_precision(i.precision, i.engine); })
            any |= backbone_.set_weight_precision(i.precision, i.engine) == nn::Precision::bf16;
        std::apply([&](auto&... n) { (set(n), ...); }, nodes_);
        std::apply([&](auto&... e) { (set(e), ...); }, edges_);
        return precision_in_effect_ = any ? nn::Precision::bf16 : nn::Precision::fp32;
    }
    nn::Precision apply_inference() {
        // Nothing to convert while r4d's own fp32 code is asked for and runs (no copy of the
        // weights); without a CNN backbone the engine is moot.
        constexpr bool engine_matters = requires { backbone_.engine(); };
        const nn::Engine wanted = engine_matters ? inference_.engine : nn::Engine::reference;
        if (inference_.precision == nn::Precision::fp32 && wanted == nn::Engine::reference &&
            precision_in_effect_ == nn::Precision::fp32 && backbone_engine() == nn::Engine::reference)
            return precision_in_effect_;
        return apply_inference(inference_);
    }
    nn::Engine backbone_engine() const {
        if constexpr (requires { backbone_.engine(); }) return backbone_.engine();
        else return nn::Engine::reference;
    }

    template <class Tuple, class Fn>
    static void visit_indexed(Tuple& t, Fn& f, const std::string& prefix) {
        int i = 0;
        std::apply([&](auto&... c) { ((c.visit_parameters(f, nn::join(prefix, std::to_string(i++)))), ...); }, t);
    }

    // f(part, its scratch) for every part of a tuple, in order.
    template <class Parts, class Scratches, class Fn>
    static void zip(Parts& parts, Scratches& scratches, Fn&& f) {
        [&]<std::size_t... I>(std::index_sequence<I...>) {
            (f(std::get<I>(parts), std::get<I>(scratches)), ...);
        }(std::make_index_sequence<std::tuple_size_v<std::remove_const_t<Parts>>>{});
    }

    // The heads' view of a batch run into ws (the fusion weights: ws's for inference, the
    // policy's own for training).
    template <class Self>
    static HeadInput head_input(Self& self, const Workspace& ws) {
        const bool pairs = has_pairs && ws.graph_.pairs() > 0;
        const Matrix* weights = &ws.weights_;
        if constexpr (has_pairs && !std::is_const_v<Self>) weights = &self.fusion_.weights();
        return HeadInput{ws.graph_, ws.head_in_, pairs ? &ws.pair_rows_ : nullptr, pairs ? weights : nullptr,
                         self.opt_.distance_scale};
    }

    // One forward over a batch into ws. For a const estimator the inference path: every part's
    // infer, with its scratch in ws. Otherwise the training path: every part's forward, which
    // caches what backward reads (ws is then the estimator's own train_).
    template <class Self>
    static void run(Self& self, std::span<const Frame* const> frames, std::span<const double> offsets, Workspace& ws) {
        constexpr bool training = !std::is_const_v<Self>;
        // A part's output: forward(args...) in training, infer(args..., scratch) otherwise.
        const auto output = [](auto& part, auto& scratch, const auto&... args) -> decltype(auto) {
            if constexpr (training) return part.forward(args...);
            else return part.infer(args..., scratch);
        };
        graph::GraphOptions gopt = self.opt_.graph;
        if constexpr (!has_pairs) gopt.max_refs = 0;
        graph::build(frames, gopt, offsets, ws.graph_);
        const auto& g = ws.graph_;
        const int T = g.targets();
        if constexpr (training) self.features_ = nullptr;
        if (T == 0) return;  // nothing to estimate (and no blocks of empty matrices)
        Context ctx{g};
        ctx.spatial_scale = B::has_features ? 1.0f / static_cast<float>(self.backbone_.stride()) : 1.0f;
        ctx.distance_scale = self.opt_.distance_scale;
        ctx.training = training;
        if constexpr (B::has_features) {
            self.stack_images(frames, ws.input_);
            if (training && self.opt_.freeze_backbone) {  // the inference path; backward stops at the features
                ctx.features = &std::as_const(self.backbone_).infer(ws.input_, ws.backbone_);
            } else {
                ctx.features = &output(self.backbone_, ws.backbone_, ws.input_);
            }
            if constexpr (training) {
                if (!self.opt_.freeze_backbone) {
                    self.features_ = ctx.features;
                    self.feature_grad_ = xt::zeros<float>(ctx.features->shape());
                    ctx.feature_grad = &self.feature_grad_;
                }
            }
        }

        // Node embeddings of targets, and of references when an edge reads them: one batched call.
        node_boxes(g, ws.boxes_, ws.box_frames_, ws.box_classes_);
        const NodeBoxes boxes{ws.boxes_, ws.box_frames_, ws.box_classes_};
        resize(ws.node_emb_, static_cast<Eigen::Index>(ws.boxes_.size()), self.node_width_);
        Eigen::Index col = 0;
        zip(self.nodes_, ws.nodes_, [&](auto& n, auto& s) {
            ws.node_emb_.middleCols(col, n.dim()) = output(n, s, ctx, boxes);
            col += n.dim();
        });
        if constexpr (embeds_references) {
            assign(ws.ref_nodes_, ws.node_emb_.bottomRows(g.references()));
            ctx.reference_nodes = &ws.ref_nodes_;
            if constexpr (training) ctx.reference_node_grad = &self.d_ref_nodes_;
        }
        const auto target_emb = ws.node_emb_.topRows(T);

        // Pair embeddings [target | edge parts], fusion and heads (a batch without pairs gives
        // every target zeros in the reference part).
        const int P = g.pairs();
        set_zero(ws.head_in_, T, self.width_);
        ws.head_in_.leftCols(self.node_width_) = target_emb;
        if constexpr (has_pairs) {
            if (P > 0) {
                ws.pair_rows_.reset(P);
                ws.pair_rows_.add_gathered(target_emb, g.pair_target);
                zip(self.edges_, ws.edges_, [&](auto& e, auto& s) {
                    if constexpr (std::remove_cvref_t<decltype(e)>::rows == EdgeRows::per_pair)
                        ws.pair_rows_.add_dense(output(e, s, ctx));
                    else
                        ws.pair_rows_.add_gathered(output(e, s, ctx), g.pair_ref);
                });
                ws.sets_.assign(g.pair_offsets.begin(), g.pair_offsets.end());
                const Eigen::Index ref_width = self.width_ - self.node_width_;
                if constexpr (training)
                    ws.head_in_.rightCols(ref_width) = self.fusion_.forward(ws.pair_rows_, ws.sets_).rightCols(ref_width);
                else
                    ws.head_in_.rightCols(ref_width) =
                        self.fusion_.infer(ws.pair_rows_, ws.sets_, ws.weights_, ws.fusion_).rightCols(ref_width);
            }
        }
        const HeadInput in = head_input(self, ws);
        zip(self.heads_, ws.heads_, [&](auto& h, auto& s) {
            if constexpr (training) h.forward(in);
            else h.infer(in, s);
        });
    }

    // The boxes the node extractors embed: the targets, then the references when an edge reads them.
    static void node_boxes(const graph::Graph& g, std::vector<Box2D>& boxes, std::vector<int>& frames,
                           std::vector<int>& classes) {
        boxes.assign(g.target_box.begin(), g.target_box.end());
        frames.assign(g.target_frame.begin(), g.target_frame.end());
        classes.assign(g.target_class.begin(), g.target_class.end());
        if constexpr (embeds_references) {
            boxes.insert(boxes.end(), g.ref_box.begin(), g.ref_box.end());
            frames.insert(frames.end(), g.ref_frame.begin(), g.ref_frame.end());
            classes.insert(classes.end(), g.ref_class.begin(), g.ref_class.end());
        }
    }

    // Image batch {N, H, W, Cin}: RGB, plus the sparse depth (metres / distance scale) as a 4th channel.
    void stack_images(std::span<const Frame* const> frames, Tensor4& input) const {
        const int cin = backbone_.in_channels();
        const Frame& f0 = *frames.front();
        require(f0.image.has_value(), "Estimator", "frame '", f0.id, "' has no image but the backbone needs one");
        input.resize({frames.size(), static_cast<std::size_t>(f0.height), static_cast<std::size_t>(f0.width),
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
                std::copy(img.data(), img.data() + img.size(), input.data() + n * img.size());
                continue;
            }
            for (int y = 0; y < f.height; ++y)
                for (int x = 0; x < f.width; ++x) {
                    for (int c = 0; c < 3; ++c) input(n, y, x, c) = img(y, x, c);
                    if (cin == 4) input(n, y, x, 3) = (*f.depth)(y, x, 0) / static_cast<float>(opt_.distance_scale);
                }
        }
    }

    // Backward from what the heads' losses left in d_head_in_ and d_pairs_, through the batch
    // run() left in train_.
    void backward() {
        const auto& g = train_.graph_;
        const int T = g.targets(), P = g.pairs();
        Context ctx{g};
        ctx.features = features_;
        ctx.feature_grad = features_ ? &feature_grad_ : nullptr;
        ctx.spatial_scale = B::has_features ? 1.0f / static_cast<float>(backbone_.stride()) : 1.0f;
        ctx.distance_scale = opt_.distance_scale;
        ctx.training = true;
        if constexpr (embeds_references) {
            ctx.reference_nodes = &train_.ref_nodes_;
            ctx.reference_node_grad = &d_ref_nodes_;
            set_zero(d_ref_nodes_, g.references(), node_width_);
        }
        set_zero(d_node_emb_, train_.node_emb_.rows(), node_width_);
        d_node_emb_.topRows(T) = d_head_in_.leftCols(node_width_);
        if constexpr (has_pairs) {
            if (P > 0) {
                const Eigen::Index ref_width = width_ - node_width_;
                set_zero(d_fused_, T, width_);
                d_fused_.rightCols(ref_width) = d_head_in_.rightCols(ref_width);
                fusion_.backward(d_fused_, d_pairs_);
                d_node_emb_.topRows(T) += d_pairs_[0];
                std::size_t block = 1;  // block 0: the target
                std::apply([&](auto&... e) { (e.backward(ctx, d_pairs_[block++]), ...); }, edges_);
            }
        }
        if constexpr (embeds_references) d_node_emb_.bottomRows(g.references()) += d_ref_nodes_;
        Eigen::Index col = 0;
        std::apply([&](auto&... n) {
            ((n.backward(ctx, Matrix(d_node_emb_.middleCols(col, n.dim()))), col += n.dim()), ...);
        }, nodes_);
        if constexpr (B::has_features)
            if (features_) backbone_.backward(feature_grad_);
    }

    EstimatorOptions opt_;
    B backbone_;
    Inference inference_;
    nn::Precision precision_in_effect_ = nn::Precision::fp32;
    std::tuple<N...> nodes_;
    std::tuple<E...> edges_;
    F fusion_;
    std::tuple<H...> heads_;
    Eigen::Index node_width_ = 0, width_ = 0;  // node embeddings; pairs and head inputs
    bool training_ = false;
    mutable detail::Pool<Workspace> pool_;  // predict's workspaces
    std::map<std::string, std::string> kept_metadata_;  // metadata(): set by a load that succeeds

    // The training path's batch (its scratches stay unused: the parts cache in themselves) and
    // gradients, kept across calls (allocated once, reused).
    Workspace train_;
    const Tensor4* features_ = nullptr;  // the backbone's map of the last training batch
    Tensor4 feature_grad_;
    nn::PairGrads d_pairs_;
    Matrix label_, d_head_in_, d_fused_, d_node_emb_, d_ref_nodes_;
};

// The members a named composition's extern declaration keeps out of a unit (models.hpp,
// "compiled once"), defined out of the class: g++ instantiates an inline member of an extern
// template anyway, to inline it.
template <class B, class... N, class... E, class F, class... H>
Estimator<B, nodes<N...>, edges<E...>, F, heads<H...>>::Estimator(EstimatorOptions options, B backbone)
    : opt_(options), backbone_(std::move(backbone)) {
    require(opt_.distance_scale > 0 && std::isfinite(opt_.distance_scale), "Estimator",
            "distance_scale must be positive");
    require(opt_.threads >= 0, "Estimator", "threads must be >= 0 (0: the caller's), got ", opt_.threads);
    Rng rng(opt_.seed);
    SetupInfo info{.distance_scale = opt_.distance_scale};
    backbone_.setup(info, rng);
    if constexpr (B::has_features) info.feature_channels = backbone_.out_channels(), info.feature_stride = backbone_.stride();
    std::apply([&](auto&... n) { (n.setup(info, rng), ...); }, nodes_);
    std::apply([&](auto&... n) { ((info.node_width += n.dim()), ...); }, nodes_);
    node_width_ = info.node_width;
    info.part_widths = {node_width_};
    std::apply([&](auto&... e) { ((e.setup(info, rng), info.part_widths.push_back(e.dim())), ...); }, edges_);
    for (Eigen::Index w : info.part_widths) info.pair_width += w;
    width_ = info.pair_width;
    fusion_.setup(info, rng);
    std::apply([&](auto&... h) { (h.setup(info, rng), ...); }, heads_);
    if (opt_.freeze_backbone)
        backbone_.visit_parameters([](const std::string&, nn::Parameter& p) { p.frozen = true; });
    apply_inference();
}

template <class B, class... N, class... E, class F, class... H>
Estimator<B, nodes<N...>, edges<E...>, F, heads<H...>>::~Estimator() = default;

template <class B, class... N, class... E, class F, class... H>
auto Estimator<B, nodes<N...>, edges<E...>, F, heads<H...>>::predict(std::span<const Frame* const> frames,
                                                                   Workspace& ws) const
    -> std::vector<std::vector<TargetPrediction>> {
    std::optional<nn::ThreadScope> threads;
    if (opt_.threads > 0) threads.emplace(opt_.threads);
    run(*this, frames, {}, ws);
    // Only the results allocate (each vector once, at its final size).
    std::vector<std::vector<TargetPrediction>> out(frames.size());
    for (std::size_t f = 0; f < frames.size(); ++f) out[f].reserve(frames[f]->targets.size());
    const auto& g = ws.graph_;
    const HeadInput in = head_input(*this, ws);
    int ref_base = 0, frames_before = 0;  // the graph numbers references across the batch, results per frame
    for (int t = 0; t < g.targets(); ++t) {
        TargetPrediction p;
        const int fi = g.target_frame[t];  // non-decreasing: targets are in frame order
        for (; frames_before < fi; ++frames_before) ref_base += static_cast<int>(frames[frames_before]->references.size());
        const double raw = std::get<0>(heads_).distance(in, t, std::get<0>(ws.heads_));
        require(std::isfinite(raw), "Estimator::predict", "non-finite prediction for target ", t, " of frame '",
                frames[fi]->id, "'");
        p.distance = std::max(opt_.min_distance, raw);
        const auto n = static_cast<std::size_t>(g.pairs_of(t));
        p.references.reserve(n);
        p.weights.reserve(n);
        for (int q = g.pair_offsets[t]; q < g.pair_offsets[t + 1]; ++q) {
            p.references.push_back(g.pair_ref[q] - ref_base);
            p.weights.push_back(ws.weights_(q, 0));
        }
        zip(heads_, ws.heads_, [&](const auto& h, const auto& s) { h.describe(in, t, p, s); });
        out[static_cast<std::size_t>(fi)].push_back(std::move(p));
    }
    return out;
}

template <class B, class... N, class... E, class F, class... H>
auto Estimator<B, nodes<N...>, edges<E...>, F, heads<H...>>::train_step(std::span<const Frame* const> frames,
                                                                      std::span<const double> offsets,
                                                                      const LossWeights& w) -> StepLosses {
    std::optional<nn::ThreadScope> threads;
    if (opt_.threads > 0) threads.emplace(opt_.threads);
    if (!training_) train(true);
    run(*this, frames, offsets, train_);
    const auto& g = train_.graph_;
    const int T = g.targets(), P = g.pairs();
    StepLosses losses;
    losses.targets = T;
    losses.pairs = P;
    if (T == 0) return losses;
    // Labels in network units.
    resize(label_, T, 1);
    {
        int t = 0;
        for (const Frame* f : frames)
            for (const Target& target : f->targets) {
                require(target.distance && std::isfinite(*target.distance) && *target.distance > 0,
                        "Estimator::train_step", "target ", t, " of frame '", f->id,
                        "' needs a finite positive ground-truth distance, got ",
                        target.distance ? std::to_string(*target.distance) : std::string("none"));
                label_(t, 0) = static_cast<float>((*target.distance + (offsets.empty() ? 0.0 : offsets[t])) /
                                                  opt_.distance_scale);
                ++t;
            }
    }
    set_zero(d_head_in_, T, width_);
    if (P > 0) d_pairs_.reset(train_.pair_rows_);
    const HeadInput in = head_input(*this, train_);
    HeadGrads d{d_head_in_, P > 0 ? &d_pairs_ : nullptr};
    std::apply([&](auto&... h) {
        ([&] {
            const HeadLoss l = h.loss(in, label_, w, d);
            losses.heads.emplace_back(std::remove_cvref_t<decltype(h)>::name, l.value);
            losses.total += l.weight * l.value;
        }(), ...);
    }, heads_);
    backward();
    return losses;
}

template <class B, class... N, class... E, class F, class... H>
void Estimator<B, nodes<N...>, edges<E...>, F, heads<H...>>::save(const std::filesystem::path& path,
                                                                 std::map<std::string, std::string> metadata) {
    for (const auto& [key, value] : kept_metadata_) metadata.emplace(key, value);
    metadata["r4d.signature"] = signature();
    const std::vector<std::string> kinds = reference_kind_table();
    metadata[reference_kinds_key] = nlohmann::json(kinds).dump();
    io::SafeTensors file = io::collect_weights(*this);
    const Frame f = sample::make_sample_frame(B::has_features, B::has_features && backbone_.in_channels() == 4,
                                              kinds.size());
    const Inference chosen = inference_;  // the sample's predictions are the fp32 reference's
    apply_inference({nn::Precision::fp32, nn::Engine::reference});
    const auto predictions = predict(f);
    inference_ = chosen;
    apply_inference();
    sample::store(file, f, predictions);
    io::write_weight_file(std::move(file), path, std::move(metadata));
}

template <class B, class... N, class... E, class F, class... H>
auto Estimator<B, nodes<N...>, edges<E...>, F, heads<H...>>::load(const std::filesystem::path& path,
                                                                 SampleCheck check) -> LoadReport {
    const auto file = io::read_safetensors(path);
    LoadReport report = load_file(file, path, check);
    kept_metadata_.clear();
    for (const auto& [key, value] : file.metadata)
        if (key != "r4d.signature" && key != "r4d.format" && key != sample::metadata_key && key != reference_kinds_key)
            kept_metadata_.emplace(key, value);
    return report;
}

}  // namespace r4d

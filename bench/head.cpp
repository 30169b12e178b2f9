// The paper's R4D head and its parts, timed on the shapes of bench/compare_torch.py:
//   Machine/SgemmPeak, Machine/DramRead   the machine's SGEMM peak (Eigen, 2048^3) and DRAM read
//                                         bandwidth (a 1 GiB sum), measured in this binary
//   RoiAlign/boxes:N                      7x7 crops of the ResNet-50 layer3 map of a KITTI image
//                                         (1 x 24 x 78 x 1024, stride 16, aligned, sampling 2)
//   RoiFc/rows:N                          one ROI FC (50176 -> 1024) on N crops
//   RoiFcBf16/rows:N                      the same with bf16 weights (Linear::set_weight_precision)
//   AfterFc/targets:T/refs:R              fusion (Attention<2,256>) and both heads on T x R pairs
//   Head/targets:T/refs:R                 the whole head through Estimator::predict on a fixed map
//   EndToEnd/refs:R                       backbone (ResNet-50 to layer3, 384 x 1248) + head, 1 target
//   Machine/GemmOnednn/bf16:B             oneDNN's matmul at 2048^3, fp32 (B=0) or bf16 (B=1): the
//                                         GEMM peaks of bench/compare_frame.py
//   Trunk/depth:D/mode:M                  the trunk alone (ResNet-D to layer3, 384 x 1248), GFLOP/s
//   Frame/depth:D/targets:T/refs:R/mode:M a KITTI-sized frame end to end (trunk + paper head)
//     mode 0: fp32, r4d's own code (the reference); 1: fp32, oneDNN trunk; 2: bf16 (oneDNN trunk,
//     bf16 ROI FCs); the oneDNN modes skip with a message where the build or the CPU lacks them
//   TrainStep/targets:T/refs:R            Estimator::train_step of the head (forward + backward)
//   RecipeStep/part:P/mode:M              the world recipe's training step of image R4D and its
//                                         parts (see RecipeStep; bench/compare_train.py --recipe)
// Backbone trunks alone are timed by bench_cnn (Trunk<18>, Trunk<50>); not repeated here.
// Times are CPU time (the 2-core machine is shared). r4d is single-threaded unless built with
// -fopenmp (then $R4D_THREADS sets the calling thread's count; see nn/threads.hpp).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <unordered_map>

#include <r4d/cnn.hpp>
#include <r4d/estimator.hpp>
#include <r4d/nn/optim.hpp>

using namespace r4d;

namespace {

constexpr int kChannels = 1024, kStride = 16, kMapH = 24, kMapW = 78, kImageW = 1248, kImageH = 384;
const int kThreads = nn::set_threads(std::getenv("R4D_THREADS") ? std::atoi(std::getenv("R4D_THREADS")) : 1);

// The head as a backbone-less estimator: this "backbone" hands out a fixed map (layer3-sized by
// default).
struct FixedMap {
    static constexpr bool has_features = true;
    Tensor4 map;
    int channels = kChannels, map_stride = kStride;
    static std::string signature() { return "FixedMap"; }
    void setup(const SetupInfo&, Rng&) {}
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}
    int out_channels() const { return channels; }
    int stride() const { return map_stride; }
    int in_channels() const { return 3; }
    const Tensor4& forward(const Tensor4&) { return map; }
    void backward(const Tensor4&) {}
    void train(bool) {}
    struct Scratch {};
    const Tensor4& infer(const Tensor4&, Scratch&) const { return map; }
};

template <class B>
using PaperR4D = Estimator<B, nodes<RoiEmbedding<1024>>, edges<SharedReference, UnionEmbedding<1024>, GeoDistance<256>>,
                           fusion::Attention<2, 256>, heads<AbsoluteHead, RelativeHead>>;

Tensor4 layer3_map() {
    Tensor4 f = Tensor4::from_shape({1, kMapH, kMapW, kChannels});
    Rng rng(1);
    for (auto& v : f) v = static_cast<float>(rng.uniform(-1.0, 1.0));
    return f;
}

// KITTI-like boxes (16-400 px wide, 16-200 px high) inside the 1248 x 384 image.
Box2D random_box(Rng& rng) {
    const double w = rng.uniform(16, 400), h = rng.uniform(16, 200);
    const double x = rng.uniform(0, kImageW - w), y = rng.uniform(0, kImageH - h);
    return Box2D(x, y, x + w, y + h);
}

Frame paper_frame(int targets, int refs, bool with_image = true) {
    Rng rng(3);
    Frame f;
    f.id = "bench";
    f.width = kImageW;
    f.height = kImageH;
    if (with_image) {
        Image img = xt::zeros<float>({std::size_t(kImageH), std::size_t(kImageW), std::size_t(3)});
        for (auto& v : img) v = static_cast<float>(rng.uniform());
        f.image = img;
    }
    for (int t = 0; t < targets; ++t) f.targets.push_back({random_box(rng), "Car", rng.uniform(40, 120)});
    for (int r = 0; r < refs; ++r) f.references.push_back({random_box(rng), rng.uniform(5, 40)});
    return f;
}

// One shared head (two 205 MB FCs: build once).
PaperR4D<FixedMap>& head() {
    static auto est = [] {
        FixedMap b;
        b.map = layer3_map();
        return std::make_unique<PaperR4D<FixedMap>>(EstimatorOptions{}, std::move(b));
    }();
    return *est;
}

void Machine_SgemmPeak(benchmark::State& state) {
    const Eigen::Index n = 2048;
    const Matrix a = Matrix::Random(n, n), b = Matrix::Random(n, n);
    Matrix c(n, n);
    for (auto _ : state) {
        c.noalias() = a * b;
        benchmark::DoNotOptimize(c.data());
    }
    state.counters["GFLOPs"] = benchmark::Counter(2.0 * n * n * n * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["threads"] = kThreads;
}

void Machine_DramRead(benchmark::State& state) {
    const std::size_t n = std::size_t(1) << 28;  // 1 GiB of floats: far beyond every cache
    std::vector<float> v(n, 1.0f);
    for (auto _ : state) {
        benchmark::DoNotOptimize(Eigen::Map<const Eigen::ArrayXf>(v.data(), Eigen::Index(n)).sum());
    }
    state.counters["GBps"] = benchmark::Counter(double(n) * 4 * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void RoiAlign(benchmark::State& state) {
    static const Tensor4 map = layer3_map();
    Rng rng(2);
    std::vector<cnn::RoiBox> boxes;
    for (int i = 0; i < state.range(0); ++i) boxes.emplace_back(0, random_box(rng));
    cnn::RoiAlign roi({.output_height = 7, .output_width = 7, .spatial_scale = 1.0f / kStride, .sampling_ratio = 2,
                       .aligned = true});
    Matrix out;
    roi.forward(map, boxes, out);  // warm-up: first touch of the output buffer
    for (auto _ : state) {
        roi.forward(map, boxes, out);
        benchmark::DoNotOptimize(out.data());
    }
}

nn::Linear roi_fc() {
    Rng rng(4);
    return nn::Linear(7 * 7 * kChannels, 1024, rng);
}

void time_fc(benchmark::State& state, nn::Linear& fc) {
    const Matrix x = Matrix::Random(state.range(0), fc.in_features());
    fc.forward(x, nn::Keep::none);  // warm-up
    for (auto _ : state) benchmark::DoNotOptimize(fc.forward(x, nn::Keep::none).data());
    const double flops = 2.0 * double(x.rows()) * double(fc.in_features()) * 1024;
    state.counters["GFLOPs"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["weight_GBps"] =
        benchmark::Counter(double(fc.weight.value.size()) * 4e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void RoiFc(benchmark::State& state) {
    static nn::Linear fc = roi_fc();
    time_fc(state, fc);
}

// The same FC with its bf16 weight copy (weight_GBps still counts fp32 bytes; bf16=0: the CPU or
// the build lacks AVX512_BF16 and this is the fp32 product).
void RoiFcBf16(benchmark::State& state) {
    static nn::Linear fc = [] {
        nn::Linear l = roi_fc();
        l.set_weight_precision(nn::Precision::bf16);
        return l;
    }();
    time_fc(state, fc);
    state.counters["bf16"] = fc.weight_precision() == nn::Precision::bf16;
}

// Fusion and heads exactly as Estimator::forward runs them after the ROI FCs: the pairs as
// nn::PairRows [target (gathered) | reference (gathered) | union | geo-distance].
void AfterFc(benchmark::State& state) {
    const int T = int(state.range(0)), R = int(state.range(1)), P = T * R;
    const Eigen::Index width = 1024 + 1024 + 1024 + 256;
    Rng rng(5);
    const SetupInfo info{.pair_width = width};
    fusion::Attention<2, 256> att;
    AbsoluteHead abs_head;
    RelativeHead rel_head;
    att.setup(info, rng);
    abs_head.setup(info, rng);
    rel_head.setup(info, rng);
    const Matrix targets = Matrix::Random(T, 1024).cwiseAbs(), refs = Matrix::Random(R, 1024).cwiseAbs();
    const Matrix unions = Matrix::Random(P, 1024).cwiseAbs(), geo = Matrix::Random(P, 256).cwiseAbs();
    std::vector<int> pair_target, pair_ref;
    std::vector<Eigen::Index> offsets{0};
    for (int t = 0; t < T; ++t) {
        for (int r = 0; r < R; ++r) pair_target.push_back(t), pair_ref.push_back(r);
        offsets.push_back(offsets.back() + R);
    }
    nn::PairRows pairs(P);
    pairs.add_gathered(targets, pair_target);
    pairs.add_gathered(refs, pair_ref);
    pairs.add_dense(unions);
    pairs.add_dense(geo);
    const nn::Sets sets(offsets);
    Matrix head_in(T, width);
    const graph::Graph graph;  // the heads' forward reads the embeddings only
    const HeadInput in{graph, head_in, &pairs, &att.weights()};
    att.forward(pairs, sets);  // warm-up: buffers sized
    for (auto _ : state) {
        const Matrix& fused = att.forward(pairs, sets);
        head_in.leftCols(1024) = targets;
        head_in.rightCols(width - 1024) = fused.rightCols(width - 1024);
        abs_head.forward(in);
        rel_head.forward(in);
        benchmark::ClobberMemory();
    }
}

void Head(benchmark::State& state) {
    auto& est = head();
    const Frame f = paper_frame(int(state.range(0)), int(state.range(1)));
    est.predict(f);  // warm-up: buffers sized
    for (auto _ : state) benchmark::DoNotOptimize(est.predict(f).data());
}

void EndToEnd(benchmark::State& state) {
    static auto est = std::make_unique<PaperR4D<backbone::ResNet<50>>>();
    const Frame f = paper_frame(1, int(state.range(0)));
    est->predict(f);
    for (auto _ : state) benchmark::DoNotOptimize(est->predict(f).data());
}

// The paper estimator on ResNet-<depth>, built once per depth, in inference mode `mode`
// (see the header); false where that mode cannot run here.
template <int Depth>
PaperR4D<backbone::ResNet<Depth>>& paper_estimator() {
    static auto est = std::make_unique<PaperR4D<backbone::ResNet<Depth>>>();
    return *est;
}
template <class Est>
bool set_mode(benchmark::State& state, Est& est, int mode) {
    const nn::Precision want = mode == 2 ? nn::Precision::bf16 : nn::Precision::fp32;
    const nn::Engine engine = mode == 0 ? nn::Engine::reference : nn::Engine::onednn;
    const bool ok = est.set_weight_precision(want, engine) == want &&
                    est.backbone().engine() == engine;
    if (!ok) state.SkipWithError(mode == 2 ? "no bf16 here (oneDNN in the build, AVX512_BF16 in the CPU)"
                                            : "r4d was built without oneDNN");
    return ok;
}

void Machine_GemmOnednn(benchmark::State& state) {
#ifdef R4D_HAVE_ONEDNN
    using dt = dnnl::memory::data_type;
    using tag = dnnl::memory::format_tag;
    const std::int64_t n = 2048;
    const dt t = state.range(0) ? dt::bf16 : dt::f32;
    nn::ThreadScope threads;  // for the primitive's making too (oneDNN fixes its count then)
    auto& eng = onednn::cpu_engine();
    const dnnl::matmul::desc d(dnnl::memory::desc({n, n}, t, tag::ab), dnnl::memory::desc({n, n}, t, tag::any),
                               dnnl::memory::desc({n, n}, dt::f32, tag::ab));
    const dnnl::matmul::primitive_desc pd(d, eng);
    dnnl::memory a(pd.src_desc(), eng), b(pd.weights_desc(), eng), c(pd.dst_desc(), eng);
    std::memset(a.get_data_handle(), 0, pd.src_desc().get_size());  // zeros: the rate does not depend on values
    std::memset(b.get_data_handle(), 0, pd.weights_desc().get_size());
    dnnl::matmul mm(pd);
    dnnl::stream stream(eng);
    const std::unordered_map<int, dnnl::memory> args{{DNNL_ARG_SRC, a}, {DNNL_ARG_WEIGHTS, b}, {DNNL_ARG_DST, c}};
    mm.execute(stream, args);  // warm-up
    stream.wait();
    for (auto _ : state) {
        mm.execute(stream, args);
        stream.wait();
    }
    state.counters["GFLOPs"] = benchmark::Counter(2.0 * n * n * n * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["threads"] = kThreads;
    state.SetLabel(pd.impl_info_str());
#else
    state.SkipWithError("r4d was built without oneDNN");
#endif
}

template <int Depth>
void trunk_figure(benchmark::State& state) {
    auto& est = paper_estimator<Depth>();
    if (!set_mode(state, est, int(state.range(0)))) return;
    const auto& trunk = std::as_const(est.backbone());
    const Frame f = paper_frame(1, 0);
    Tensor4 x = Tensor4::from_shape({1, std::size_t(kImageH), std::size_t(kImageW), 3});
    std::copy(f.image->begin(), f.image->end(), x.begin());
    typename backbone::ResNet<Depth>::Scratch s;
    trunk.infer(x, s);  // warm-up: the plan
    for (auto _ : state) benchmark::DoNotOptimize(trunk.infer(x, s).data());
    // the convolutions' multiply-adds, from one reference forward of the same shapes
    backbone::ResNet<Depth> shapes;
    shapes.forward(x);
    state.counters["GFLOPs"] = benchmark::Counter(shapes.last_forward_flops() * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["threads"] = kThreads;
    est.set_weight_precision(nn::Precision::fp32);
}

template <int Depth>
void frame_figure(benchmark::State& state) {
    auto& est = paper_estimator<Depth>();
    if (!set_mode(state, est, int(state.range(2)))) return;
    const Frame f = paper_frame(int(state.range(0)), int(state.range(1)));
    est.predict(f);  // warm-up
    for (auto _ : state) benchmark::DoNotOptimize(est.predict(f).data());
    state.counters["fps"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["threads"] = kThreads;
    est.set_weight_precision(nn::Precision::fp32);
}

void TrainStep(benchmark::State& state) {
    auto& est = head();
    const Frame f = paper_frame(int(state.range(0)), int(state.range(1)));
    const Frame* batch[] = {&f};
    for (auto _ : state) {
        nn::zero_grad(est);
        benchmark::DoNotOptimize(est.train_step(batch).total);
    }
    est.train(false);
}

// ---- the world recipe's training step (bench/compare_train.py --recipe) -----------------------
// What `r4d-reproduce sim` trains its image models with (models.hpp, recipes.hpp): the small trunk
// (ResNet-18 at width 0.125 to layer2, stride 8), batches of 8 frames of 320 x 96, AdamW. The
// composition is the paper's (RoiEmbedding node; shared, union and geo-distance pairs; attention;
// absolute and relative heads of 128), which tools/torch/r4d_mirror.py mirrors parameter for
// parameter: models.hpp's image R4D adds a BoxEmbedding node to it (a 9 -> 64 MLP). Boxes of the
// world's far and near vehicles (4-60 px wide), every target paired with every reference.
constexpr int kRecipeBatch = 8, kRecipeW = 320, kRecipeH = 96;
constexpr int kRecipeTargets = 6, kRecipeRefs = 8;  // per frame
template <class B>
using RecipeComposition = Estimator<B, nodes<RoiEmbedding<64>>, edges<SharedReference, UnionEmbedding<64>, GeoDistance<64>>,
                                    fusion::Attention<2, 64>, heads<BasicAbsoluteHead<128>, BasicRelativeHead<128>>>;
using RecipeR4D = RecipeComposition<backbone::ResNet<18>>;

cnn::ResNetConfig recipe_trunk_config() { return {.width = 0.125, .last_stage = 2, .seed = 1}; }

std::vector<Frame> recipe_batch() {
    Rng rng(4);
    const auto box = [&] {
        const double w = rng.uniform(4, 60), h = w * rng.uniform(0.5, 0.9);
        const double x = rng.uniform(0, kRecipeW - w), y = rng.uniform(20, kRecipeH - h);
        return Box2D(x, y, x + w, y + h);
    };
    std::vector<Frame> frames(kRecipeBatch);
    for (int i = 0; i < kRecipeBatch; ++i) {
        Frame& f = frames[std::size_t(i)];
        f.id = "recipe-" + std::to_string(i);
        f.width = kRecipeW;
        f.height = kRecipeH;
        Image img = xt::zeros<float>({std::size_t(kRecipeH), std::size_t(kRecipeW), std::size_t(3)});
        for (auto& v : img) v = static_cast<float>(rng.uniform());
        f.image = img;
        for (int t = 0; t < kRecipeTargets; ++t) f.targets.push_back({box(), "Car", rng.uniform(40, 150)});
        for (int r = 0; r < kRecipeRefs; ++r) f.references.push_back({box(), rng.uniform(5, 40)});
    }
    return frames;
}

// mode 0: fp32 on r4d's own convolutions; 1: fp32 on oneDNN's; 2: bf16 products on oneDNN's.
template <class T>
bool set_training_mode(benchmark::State& state, T& model, int mode) {
    if (mode == 1 && !onednn::available()) return state.SkipWithError("this build has no oneDNN"), false;
    if (mode == 2 && !onednn::bf16_supported()) return state.SkipWithError("no bf16 products here"), false;
    model.set_training_engine(mode == 0 ? nn::Engine::reference : nn::Engine::onednn,
                              mode == 2 ? nn::Precision::bf16 : nn::Precision::fp32);
    return true;
}

// part 0: the trainer's whole step (zero_grad, Estimator::train_step, clip_grad_norm, AdamW);
// 1: the trunk's forward alone (training mode) on the batch's images; 2: the trunk's forward and
// backward; 3: clip_grad_norm and AdamW alone; 4: the head alone (zero_grad and train_step on a
// fixed map of the trunk's output shape: the graph, ROIAlign, the FCs, fusion, heads, losses and
// their backward down to the map's gradient; the same code in every mode).
void RecipeStep(benchmark::State& state) {
    const int part = int(state.range(0)), mode = int(state.range(1));
    const std::vector<Frame> frames = recipe_batch();
    std::vector<const Frame*> batch;
    for (const Frame& f : frames) batch.push_back(&f);
    if (part == 4) {
        backbone::ResNet<18> trunk(recipe_trunk_config());
        FixedMap map;
        const Tensor4 images = xt::zeros<float>({std::size_t(kRecipeBatch), std::size_t(kRecipeH), std::size_t(kRecipeW),
                                                 std::size_t(3)});
        map.map = Tensor4::from_shape(trunk.forward(images).shape());
        Rng rng(5);
        for (auto& v : map.map) v = static_cast<float>(rng.uniform());
        map.channels = trunk.out_channels();
        map.map_stride = trunk.stride();
        RecipeComposition<FixedMap> est(EstimatorOptions{}, std::move(map));
        const auto step = [&] {
            nn::zero_grad(est);
            benchmark::DoNotOptimize(est.train_step(batch).total);
        };
        step();
        for (auto _ : state) step();
        est.train(false);
    } else if (part == 1 || part == 2) {
        backbone::ResNet<18> trunk(recipe_trunk_config());
        trunk.train(true);
        if (!set_training_mode(state, trunk, mode)) return;
        Tensor4 x({std::size_t(kRecipeBatch), std::size_t(kRecipeH), std::size_t(kRecipeW), 3});
        for (std::size_t i = 0; i < frames.size(); ++i)
            std::copy(frames[i].image->begin(), frames[i].image->end(), x.begin() + std::ptrdiff_t(i * frames[i].image->size()));
        Tensor4 grad;
        const auto step = [&] {
            const Tensor4& y = trunk.forward(x);
            if (part == 1) return benchmark::DoNotOptimize(y.data());
            grad.resize(y.shape());
            grad.fill(1e-3f);
            benchmark::DoNotOptimize(trunk.backward(grad).data());
        };
        step();  // first touch, oneDNN's primitives made
        for (auto _ : state) step();
        state.counters["forward_GFLOP"] = trunk.last_forward_flops() * 1e-9;  // per step
    } else {
        RecipeR4D est(EstimatorOptions{}, backbone::ResNet<18>(recipe_trunk_config()));
        if (!set_training_mode(state, est, mode)) return;
        nn::AdamW optimizer({.lr = 2e-3, .weight_decay = 1e-4});
        const auto step = [&] {
            if (part == 0) {
                nn::zero_grad(est);
                benchmark::DoNotOptimize(est.train_step(batch).total);
            }
            nn::clip_grad_norm(est, 10.0);
            optimizer.step(est);
        };
        nn::zero_grad(est);
        est.train_step(batch);
        step();
        for (auto _ : state) step();
        est.train(false);
        state.SetLabel(est.signature());  // compare_train.py checks it against the mirror's
    }
    state.counters["threads"] = kThreads;
}

}  // namespace

BENCHMARK(Machine_SgemmPeak)->Unit(benchmark::kMillisecond);
BENCHMARK(Machine_DramRead)->Unit(benchmark::kMillisecond);
BENCHMARK(RoiAlign)->ArgName("boxes")->Arg(10)->Arg(50)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(RoiFc)->ArgName("rows")->Arg(1)->Arg(2)->Arg(3)->Arg(6)->Arg(8)->Arg(11)->Arg(21)->Arg(51)->Arg(58)->Arg(64)->Arg(101)->Arg(128)->Arg(400)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(RoiFcBf16)->ArgName("rows")->Arg(1)->Arg(11)->Arg(51)->Arg(101)->Arg(400)->Unit(benchmark::kMillisecond);
BENCHMARK(AfterFc)->ArgNames({"targets", "refs"})->Args({1, 1})->Args({1, 2})->Args({1, 5})->Args({1, 10})
    ->Args({1, 20})->Args({1, 50})->Args({8, 50})->Unit(benchmark::kMillisecond);
BENCHMARK(Head)->ArgNames({"targets", "refs"})->Args({1, 1})->Args({1, 2})->Args({1, 5})->Args({1, 10})
    ->Args({1, 20})->Args({1, 50})->Args({8, 50})->Unit(benchmark::kMillisecond);
BENCHMARK(EndToEnd)->ArgName("refs")->Arg(0)->Arg(10)->Arg(50)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(Machine_GemmOnednn)->Name("Machine/GemmOnednn")->ArgName("bf16")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(trunk_figure<18>)->Name("Trunk/depth:18")->ArgName("mode")->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(trunk_figure<50>)->Name("Trunk/depth:50")->ArgName("mode")->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(frame_figure<18>)->Name("Frame/depth:18")->ArgNames({"targets", "refs", "mode"})
    ->ArgsProduct({{1}, {0, 50}, {0, 1, 2}})->Args({8, 50, 0})->Args({8, 50, 1})->Args({8, 50, 2})->Unit(benchmark::kMillisecond);
BENCHMARK(frame_figure<50>)->Name("Frame/depth:50")->ArgNames({"targets", "refs", "mode"})
    ->ArgsProduct({{1}, {0, 50}, {0, 1, 2}})->Args({8, 50, 0})->Args({8, 50, 1})->Args({8, 50, 2})->Unit(benchmark::kMillisecond);
BENCHMARK(TrainStep)->ArgNames({"targets", "refs"})->Args({1, 10})->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(RecipeStep)->ArgNames({"part", "mode"})->ArgsProduct({{0, 1, 2, 3}, {0, 1, 2}})->Args({4, 0})->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();

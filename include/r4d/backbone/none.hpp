#pragma once
// backbone::None: the geometry-only estimator, which reads no image (node features come from the
// box geometry, e.g. BoxEmbedding, as on KITTI labels that come without images). The other
// backbone: backbone::ResNet<Depth> (backbone/resnet.hpp).
#include <string>

#include "r4d/core/random.hpp"
#include "r4d/model/context.hpp"

namespace r4d::backbone {

struct None {
    static constexpr bool has_features = false;
    static std::string signature() { return "None"; }
    void setup(const SetupInfo&, Rng&) {}
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}
    int out_channels() const { return 0; }
    int stride() const { return 1; }
    int in_channels() const { return 0; }
    const Tensor4& forward(const Tensor4& x) { return x; }
    struct Scratch {};
    const Tensor4& infer(const Tensor4& x, Scratch&) const { return x; }
    void backward(const Tensor4&) {}
    void train(bool) {}
};

}  // namespace r4d::backbone

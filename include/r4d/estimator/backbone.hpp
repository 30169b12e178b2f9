#pragma once
// Backbones an estimator can be built on: backbone::ResNet<Depth> (cnn/resnet.hpp) and
// backbone::None, the geometry-only estimator that reads no image (node features come from the
// box geometry, e.g. BoxEmbedding, as on KITTI labels that come without images).
#include <string>

#include "r4d/cnn/resnet.hpp"
#include "r4d/estimator/context.hpp"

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
    void backward(const Tensor4&) {}
    void train(bool) {}
};

}  // namespace r4d::backbone

#pragma once
// backbone::ResNet<Depth>: torchvision's ResNet trunk (cnn/resnet_trunk.hpp) as an estimator's Backbone.
#include <string>
#include <type_traits>

#include "r4d/cnn/resnet_trunk.hpp"
#include "r4d/model/context.hpp"

namespace r4d::backbone {

// The Backbone component: r4d::backbone::ResNet<50>(config). out_channels(), stride(),
// forward(image) -> final map, backward(grad), visit_parameters, train(bool).
template <int Depth>
class ResNet : public cnn::ResNetTrunk<std::conditional_t<(Depth >= 50), cnn::Bottleneck, cnn::BasicBlock>> {
    static_assert(Depth == 18 || Depth == 34 || Depth == 50 || Depth == 101 || Depth == 152,
                  "r4d::backbone::ResNet<Depth>: Depth must be 18, 34, 50, 101 or 152");
    using Base = cnn::ResNetTrunk<std::conditional_t<(Depth >= 50), cnn::Bottleneck, cnn::BasicBlock>>;

public:
    static constexpr int depth = Depth;
    static constexpr bool has_features = true;
    explicit ResNet(cnn::ResNetConfig config = {}) : Base(cnn::resnet_layers(Depth), config) {}

    int in_channels() const { return this->config().in_channels; }
    // Initialised by the constructor (from config.seed); the estimator's setup has nothing to add.
    void setup(const SetupInfo&, Rng&) {}
    // The composition as recorded in weight files: depth and every setting that changes shapes.
    std::string signature() const {
        const auto& c = this->config();
        return "ResNet<" + std::to_string(Depth) + ">(in=" + std::to_string(c.in_channels) +
               ",width=" + std::to_string(c.width) + ",stage=" + std::to_string(c.last_stage) + ")";
    }
};

}  // namespace r4d::backbone

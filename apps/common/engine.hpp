#pragma once
// --engine and --precision, read the same way by every command that runs a trunk (r4d train,
// predict, evaluate; r4d-reproduce): the code its convolutions run on, checked against this build
// and CPU.
#include <string>

#include <r4d/nn/linear.hpp>
#include <r4d/nn/onednn.hpp>

#include "common/args.hpp"

namespace tool {

// --engine onednn|reference; without it the fastest exact engine (oneDNN where built in).
inline r4d::nn::Engine engine_flag(const args::Parsed& a) {
    const auto e = a.find("--engine");
    if (!e) return r4d::nn::fastest_exact_engine();
    if (*e == "onednn" && !r4d::onednn::available())
        throw a.error("--engine onednn: this build has no oneDNN (CMake option R4D_ONEDNN)");
    return *e == "onednn" ? r4d::nn::Engine::onednn : r4d::nn::Engine::reference;
}

// --precision for training: bf16 multiplies on oneDNN (AVX512_BF16 or AMX), so it needs both and
// `engine` oneDNN; a refusal is a usage error.
inline r4d::nn::Precision training_precision_flag(const args::Parsed& a, r4d::nn::Engine engine) {
    if (a.get("--precision", "fp32") != "bf16") return r4d::nn::Precision::fp32;
    if (!r4d::onednn::bf16_supported() || engine == r4d::nn::Engine::reference)
        throw a.error("--precision bf16 trains a trunk's convolutions on oneDNN with bf16 products: this build, "
                      "CPU or --engine cannot (it needs oneDNN and AVX512_BF16 or AMX)");
    return r4d::nn::Precision::bf16;
}

}  // namespace tool

#pragma once
// Combined<S...>: several reference sources as one. The references of each source follow those
// of the one before, in the order the sources are listed; each keeps the kind and confidence its
// source gave it, so the estimator can tell a radar reference from a LiDAR one. Every source
// draws from the same Rng in that order, so one seed fixes the whole set.
#include <cstddef>
#include <tuple>
#include <utility>
#include <vector>

#include "r4d/core/frame.hpp"
#include "r4d/core/random.hpp"
#include "r4d/references/scene.hpp"

namespace r4d {

template <ReferenceSource... S>
class Combined {
public:
    Combined() = default;
    explicit Combined(S... sources) : sources_(std::move(sources)...) {}

    template <std::size_t I>
    const auto& source() const { return std::get<I>(sources_); }

    std::vector<Reference> references(const SceneRecord& scene, Rng& rng) const {
        std::vector<Reference> out;
        const auto append = [&](const auto& s) {  // each source's references checked under its own name
            for (Reference& r : collect_references(s, scene, rng)) out.push_back(std::move(r));
        };
        std::apply([&](const auto&... s) { (append(s), ...); }, sources_);  // a fold runs left to right
        return out;
    }

private:
    std::tuple<S...> sources_;
};

}  // namespace r4d

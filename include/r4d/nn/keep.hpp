#pragma once
// What a layer's forward keeps of its input for backward (Linear, Conv2d, BatchNorm2d):
//   copy       a copy, the default: the caller may overwrite or free its buffer at once;
//   reference  the caller's object itself, which must then stay alive and unchanged until the
//              layer's backward: a network's own buffers (a trunk's maps, a head's ROI crops, an
//              MLP's hidden rows), where a copy of each would be one more pass over every buffer
//              of a training step;
//   none       nothing: inference, no backward follows (backward then refuses to run).
// KeptInput holds what was kept; every layer keeps its input through one.

namespace r4d::nn {

enum class Keep { copy, reference, none };

template <class T>
class KeptInput {
public:
    void keep(const T& x, Keep how) {
        borrowed_ = how == Keep::reference ? &x : nullptr;
        if (how == Keep::copy) copy_ = x;
        held_ = how != Keep::none;
    }
    // Whether the last keep kept anything.
    bool held() const { return held_; }
    // The kept input (valid while held()).
    const T& get() const { return borrowed_ ? *borrowed_ : copy_; }

private:
    T copy_{};
    const T* borrowed_ = nullptr;
    bool held_ = false;
};

}  // namespace r4d::nn

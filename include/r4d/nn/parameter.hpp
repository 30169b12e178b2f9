#pragma once
// Parameter: a trainable (or frozen) tensor with its gradient and a stable dotted name.
//
// Visitor contract, shared by every component of r4d:
//     template <class F> void visit_parameters(F&& f, const std::string& prefix = "");
// calls f(const std::string& full_name, Parameter& p) once per parameter, in a fixed order,
// with full_name = join(prefix, local_name) ("fusion.subgraph.0.linear.weight"). Optimisers,
// weight files and the PyTorch mirror all address parameters by these names.
//
// Layout: values are row-major float32 matrices. Linear weights are [out, in] like PyTorch's, so
// PyTorch state dicts load without reshuffling. Tensors of higher rank are stored flattened in
// `value` with their logical shape in `shape` (e.g. a conv weight keeps PyTorch's
// [out, in, kh, kw] as its logical shape; the layer documents its storage order).
// Buffers (BatchNorm running statistics) are Parameters with frozen = true and no gradient use.
#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "r4d/core/tensor.hpp"

namespace r4d::nn {

inline std::string join(const std::string& prefix, const std::string& name) {
    return prefix.empty() ? name : prefix + "." + name;
}

struct Parameter {
    Matrix value;
    Matrix grad;
    std::vector<std::int64_t> shape;  // logical shape (PyTorch's), product = value.size()
    bool frozen = false;              // true: optimisers skip it (buffers, frozen layers)

    Parameter() = default;
    Parameter(Eigen::Index rows, Eigen::Index cols, bool frozen_ = false)
        : value(Matrix::Zero(rows, cols)), grad(Matrix::Zero(rows, cols)), shape{rows, cols}, frozen(frozen_) {}
    Parameter(std::vector<std::int64_t> logical_shape, Eigen::Index rows, Eigen::Index cols, bool frozen_ = false)
        : value(Matrix::Zero(rows, cols)), grad(Matrix::Zero(rows, cols)), shape(std::move(logical_shape)),
          frozen(frozen_) {}

    // Parameter({n}, rows, cols) would otherwise bind {n} to `rows` and cols to `frozen_`: spell
    // the logical shape as std::vector<std::int64_t>{n}.
    template <class NotBool>
        requires(!std::is_same_v<NotBool, bool>)
    Parameter(Eigen::Index, Eigen::Index, NotBool) = delete;

    Eigen::Index size() const { return value.size(); }
    void zero_grad() { grad.setZero(); }
};

// Helpers over any component that follows the visitor contract.
template <class Component>
void zero_grad(Component& c) {
    c.visit_parameters([](const std::string&, Parameter& p) { p.zero_grad(); });
}

template <class Component>
std::int64_t parameter_count(Component& c, bool trainable_only = true) {
    std::int64_t n = 0;
    c.visit_parameters([&](const std::string&, Parameter& p) {
        if (!trainable_only || !p.frozen) n += p.size();
    });
    return n;
}

template <class Component>
std::vector<std::string> parameter_names(Component& c) {
    std::vector<std::string> names;
    c.visit_parameters([&](const std::string& name, Parameter&) { names.push_back(name); });
    return names;
}

}  // namespace r4d::nn

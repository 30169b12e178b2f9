#pragma once
// Binding weight files to components by parameter name.
//
// A component lists its parameters through the visitor contract of nn/parameter.hpp. The layout
// rule shared by every layer and the weight files: Parameter::value holds the tensor in PyTorch's
// logical order (Parameter::shape), flattened row-major, so a PyTorch state dict loads as it is;
// a layer that computes in another order (Conv2d's GEMM copy, ROI FCs that read channels-last
// crops) permutes internally, never in the file.
//
// load_weights is strict and all-or-nothing: every parameter must be present with exactly its
// shape, a floating dtype and finite values; tensors of the file that match no parameter are
// errors unless options.ignore accepts them (torchvision_extras() accepts torchvision's `fc.*`
// head and BatchNorm's `num_batches_tracked`). All problems are reported together in one
// r4d::Error, and nothing is assigned unless everything fits.
// save_weights writes every parameter (buffers included) as F32 safetensors, atomically, with
// the metadata given plus "r4d.format" = "1".
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/io/npy.hpp"
#include "r4d/io/safetensors.hpp"
#include "r4d/io/tensor_data.hpp"
#include "r4d/nn/parameter.hpp"

namespace r4d::io {

using NameFilter = std::function<bool(const std::string&)>;

// Accepts names that start with one of `prefixes` or end with one of `suffixes`.
inline NameFilter names_matching(std::vector<std::string> prefixes, std::vector<std::string> suffixes = {}) {
    return [prefixes = std::move(prefixes), suffixes = std::move(suffixes)](const std::string& name) {
        for (const auto& p : prefixes)
            if (name.starts_with(p)) return true;
        for (const auto& s : suffixes)
            if (name.ends_with(s)) return true;
        return false;
    };
}

// What a torchvision classification state dict holds beyond a backbone's parameters.
inline NameFilter torchvision_extras() { return names_matching({"fc."}, {"num_batches_tracked"}); }

struct LoadOptions {
    std::string prefix{};  // passed to visit_parameters: file names are join(prefix, local name)
    NameFilter ignore{};   // unexpected tensors it accepts are skipped; empty: none accepted
};

inline constexpr const char* weights_format_version = "1";

// Loads `tensors` (from the file `source`) into the component's parameters (see the top).
template <class Component>
void load_weights(Component& component, const TensorMap& tensors, const LoadOptions& options = {},
                  const std::string& source = "weights") {
    std::vector<std::string> missing, wrong;
    std::set<std::string> used;
    component.visit_parameters(
        [&](const std::string& name, nn::Parameter& p) {
            require(used.insert(name).second, source, "the component lists parameter '", name, "' twice");
            const auto it = tensors.find(name);
            if (it == tensors.end()) {
                missing.push_back(name + " " + shape_string(p.shape));
                return;
            }
            const TensorData& t = it->second;
            if (t.shape != p.shape)
                wrong.push_back(name + ": file has shape " + shape_string(t.shape) + ", model needs " +
                                shape_string(p.shape));
            else if (!is_floating_dtype(t.dtype))
                wrong.push_back(name + ": dtype " + t.dtype + " is not a floating type");
            else if (static_cast<Eigen::Index>(t.values.size()) != p.value.size())
                wrong.push_back(name + ": parameter holds " + std::to_string(p.value.size()) + " values for shape " +
                                shape_string(p.shape));
            else if (!std::all_of(t.values.begin(), t.values.end(), [](float v) { return std::isfinite(v); }))
                wrong.push_back(name + ": non-finite value");
        },
        options.prefix);
    std::vector<std::string> unexpected;
    for (const auto& [name, t] : tensors)
        if (!used.count(name) && !(options.ignore && options.ignore(name)))
            unexpected.push_back(name + " " + shape_string(t.shape));

    if (!missing.empty() || !unexpected.empty() || !wrong.empty()) {
        std::ostringstream os;
        os << "weights do not fit the model: " << missing.size() << " missing, " << unexpected.size()
           << " unexpected, " << wrong.size() << " mismatched";
        const auto list = [&](const char* what, const std::vector<std::string>& names) {
            for (const auto& n : names) os << "\n  " << what << ": " << n;
        };
        list("missing", missing);
        list("unexpected", unexpected);
        list("mismatched", wrong);
        throw Error(source, os.str());
    }
    component.visit_parameters(
        [&](const std::string& name, nn::Parameter& p) {
            const auto& v = tensors.at(name).values;
            std::copy(v.begin(), v.end(), p.value.data());  // row-major value = PyTorch's flat order
        },
        options.prefix);
}

template <class Component>
void load_weights(Component& component, const SafeTensors& file, const LoadOptions& options = {},
                  const std::string& source = "weights") {
    load_weights(component, file.tensors, options, source);
}

// Loads a .safetensors or .npz file, chosen by its extension.
template <class Component>
void load_weights(Component& component, const std::filesystem::path& path, const LoadOptions& options = {}) {
    const std::string ext = path.extension().string();
    require(ext == ".safetensors" || ext == ".npz", path.string(),
            "unknown weight file type (expected .safetensors or .npz)");
    load_weights(component, ext == ".npz" ? read_npz(path) : read_safetensors(path).tensors, options, path.string());
}

// Every parameter of the component under its dotted name, in PyTorch's logical shape.
template <class Component>
SafeTensors collect_weights(Component& component, const std::string& prefix = "") {
    SafeTensors st;
    component.visit_parameters(
        [&](const std::string& name, nn::Parameter& p) {
            require(element_count(p.shape, name) == p.value.size(), name, "logical shape ", shape_string(p.shape),
                    " does not match the value's ", p.value.size(), " entries");
            require(!st.tensors.count(name), "save_weights", "the component lists parameter '", name, "' twice");
            st.tensors[name] = TensorData{"F32", p.shape, std::vector<float>(p.value.data(), p.value.data() + p.value.size())};
        },
        prefix);
    return st;
}

// Writes a weight file: `st` (collect_weights' tensors and anything the caller adds) with the
// metadata given plus "r4d.format".
inline void write_weight_file(SafeTensors st, const std::filesystem::path& path,
                              std::map<std::string, std::string> metadata = {}) {
    st.metadata.merge(metadata);
    st.metadata.emplace("r4d.format", weights_format_version);
    write_safetensors(path, st);
}

template <class Component>
void save_weights(Component& component, const std::filesystem::path& path,
                  std::map<std::string, std::string> metadata = {}) {
    write_weight_file(collect_weights(component), path, std::move(metadata));
}

}  // namespace r4d::io

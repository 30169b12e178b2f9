#pragma once
// Column-wise concatenation [a | b | ...] of matrices with the same rows, and the split of its
// gradient back into the parts.
#include <initializer_list>
#include <functional>
#include <string>
#include <vector>

#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"

namespace r4d::nn {

class Concat {
public:
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    const Matrix& forward(std::initializer_list<std::reference_wrapper<const Matrix>> parts) {
        return forward(std::vector<std::reference_wrapper<const Matrix>>(parts));
    }
    const Matrix& forward(const std::vector<std::reference_wrapper<const Matrix>>& parts) {
        constexpr const char* where = "nn::Concat::forward";
        require(!parts.empty(), where, "nothing to concatenate");
        const Eigen::Index rows = parts.front().get().rows();
        widths_.clear();
        Eigen::Index total = 0;
        for (std::size_t p = 0; p < parts.size(); ++p) {
            const Matrix& m = parts[p].get();
            require(m.rows() == rows, where, "part ", p, " ", shape_of(m), " vs part 0 ", shape_of(parts.front().get()),
                    ": rows differ");
            require_finite(m, where);
            widths_.push_back(m.cols());
            total += m.cols();
        }
        y_.resize(rows, total);
        Eigen::Index col = 0;
        for (std::size_t p = 0; p < parts.size(); ++p) {
            y_.middleCols(col, widths_[p]) = parts[p].get();
            col += widths_[p];
        }
        return y_;
    }

    // The gradient of each part, in the order given to forward.
    const std::vector<Matrix>& backward(const Matrix& dy) {
        require(dy.rows() == y_.rows() && dy.cols() == y_.cols(), "nn::Concat::backward", "upstream gradient ",
                shape_of(dy), " vs expected ", shape_of(y_));
        grads_.resize(widths_.size());
        Eigen::Index col = 0;
        for (std::size_t p = 0; p < widths_.size(); ++p) {
            grads_[p] = dy.middleCols(col, widths_[p]);
            col += widths_[p];
        }
        return grads_;
    }

private:
    std::vector<Eigen::Index> widths_;
    Matrix y_;
    std::vector<Matrix> grads_;
};

}  // namespace r4d::nn

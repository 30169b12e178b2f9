#pragma once
// Operations over sets of rows (see sets.hpp): softmax within each set, mean pooling and
// weighted-sum pooling of each set to one row. These are the building blocks of Mean and
// Attention fusion.
#include <cmath>
#include <string>

#include "r4d/core/tensor.hpp"
#include "r4d/nn/check.hpp"
#include "r4d/nn/sets.hpp"

namespace r4d::nn {

// Softmax over the rows of each set, column by column (one column per attention head):
// y[i, k] = exp(x[i, k] - max) / sum_{j in set} exp(x[j, k] - max). Subtracting the set's maximum
// keeps it finite for any finite scores.
template <class = void>  // lazy: compiled only in the units that use it
class BasicSetSoftmax {
public:
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    const Matrix& forward(const Matrix& x, const Sets& sets) {
        infer(x, sets, y_);
        sets_ = sets;
        return y_;
    }
    // forward into the caller's buffer, const (nothing cached).
    const Matrix& infer(const Matrix& x, const Sets& sets, Matrix& y) const {
        constexpr const char* where = "nn::SetSoftmax::forward";
        sets.check_covers(x, where, "scores");
        require_finite(x, where);
        resize(y, x.rows(), x.cols());
        for (Eigen::Index s = 0; s < sets.count(); ++s) {
            if (sets.size(s) == 0) continue;
            auto xs = x.middleRows(sets.begin(s), sets.size(s));
            auto ys = y.middleRows(sets.begin(s), sets.size(s));
            ys = (xs.rowwise() - xs.colwise().maxCoeff()).array().exp().matrix();
            ys.array().rowwise() /= ys.colwise().sum().array();
        }
        return y;
    }

    // dx = y * (dy - sum_set(dy * y)) per column.
    const Matrix& backward(const Matrix& dy) {
        detail::check_same_shape(dy, y_, "nn::SetSoftmax::backward", "upstream gradient", "expected");
        resize(dx_, dy.rows(), dy.cols());
        for (Eigen::Index s = 0; s < sets_.count(); ++s) {
            if (sets_.size(s) == 0) continue;
            auto ys = y_.middleRows(sets_.begin(s), sets_.size(s));
            auto dys = dy.middleRows(sets_.begin(s), sets_.size(s));
            const RowVector dot = (dys.array() * ys.array()).colwise().sum();
            dx_.middleRows(sets_.begin(s), sets_.size(s)) = (ys.array() * (dys.rowwise() - dot).array()).matrix();
        }
        return dx_;
    }

private:
    Sets sets_;
    Matrix y_, dx_;
};
using SetSoftmax = BasicSetSoftmax<>;

// Mean of each set's rows: [rows x d] -> [sets x d]. An empty set gives a zero row.
template <class = void>  // lazy: compiled only in the units that use it
class BasicMeanPool {
public:
    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    const Matrix& forward(const Matrix& x, const Sets& sets) {
        infer(x, sets, y_);
        sets_ = sets;
        width_ = x.cols();
        return y_;
    }
    // forward into the caller's buffer, const (nothing cached).
    const Matrix& infer(const Matrix& x, const Sets& sets, Matrix& y) const {
        constexpr const char* where = "nn::MeanPool::forward";
        sets.check_covers(x, where, "input");
        require_finite(x, where);
        resize(y, sets.count(), x.cols());
        for (Eigen::Index s = 0; s < sets.count(); ++s) {
            if (sets.size(s) == 0)
                y.row(s).setZero();
            else
                y.row(s) = x.middleRows(sets.begin(s), sets.size(s)).colwise().mean();
        }
        return y;
    }

    const Matrix& backward(const Matrix& dy) {
        require(dy.rows() == sets_.count() && dy.cols() == width_, "nn::MeanPool::backward", "upstream gradient ",
                shape_of(dy), " vs expected ", shape_string(sets_.count(), width_));
        resize(dx_, sets_.rows(), width_);
        for (Eigen::Index s = 0; s < sets_.count(); ++s)
            for (Eigen::Index i = sets_.begin(s); i < sets_.begin(s + 1); ++i)
                dx_.row(i) = dy.row(s) / static_cast<float>(sets_.size(s));
        return dx_;
    }

private:
    Sets sets_;
    Eigen::Index width_ = 0;
    Matrix y_, dx_;
};
using MeanPool = BasicMeanPool<>;

// Weighted sum of each set's rows: y[s] = sum_{i in s} w[i] * x[i]. x is [rows x d], w is
// [rows x h] with d divisible by h: head k weights the k-th block of d / h columns (h = 1: one
// weight per row). An empty set gives a zero row.
template <class = void>  // lazy: compiled only in the units that use it
class BasicWeightedSumPool {
public:
    struct Gradients {
        const Matrix& x;
        const Matrix& weights;
    };

    template <class F>
    void visit_parameters(F&&, const std::string& = "") {}

    const Matrix& forward(const Matrix& x, const Matrix& weights, const Sets& sets) {
        constexpr const char* where = "nn::WeightedSumPool::forward";
        sets.check_covers(x, where, "input");
        sets.check_covers(weights, where, "weights");
        require(weights.cols() > 0 && x.cols() % weights.cols() == 0, where, "input ", shape_of(x), " vs weights ",
                shape_of(weights), ": the input width must be a multiple of the number of heads");
        require_finite(x, where);
        require_finite(weights, where);
        assign(x_, x);
        assign(w_, weights);
        sets_ = sets;
        const Eigen::Index heads = w_.cols(), block = x.cols() / heads;
        set_zero(y_, sets.count(), x.cols());
        for (Eigen::Index s = 0; s < sets.count(); ++s)
            for (Eigen::Index i = sets.begin(s); i < sets.begin(s + 1); ++i)
                for (Eigen::Index k = 0; k < heads; ++k)
                    y_.row(s).segment(k * block, block) += w_(i, k) * x_.row(i).segment(k * block, block);
        return y_;
    }

    // dx[i] = w[i] * dy[s]; dw[i, k] = dy[s] . x[i] over head k's block.
    Gradients backward(const Matrix& dy) {
        require(dy.rows() == sets_.count() && dy.cols() == x_.cols(), "nn::WeightedSumPool::backward",
                "upstream gradient ", shape_of(dy), " vs expected ", shape_string(sets_.count(), x_.cols()));
        const Eigen::Index heads = w_.cols(), block = x_.cols() / heads;
        resize(dx_, x_.rows(), x_.cols());
        resize(dw_, w_.rows(), heads);
        for (Eigen::Index s = 0; s < sets_.count(); ++s)
            for (Eigen::Index i = sets_.begin(s); i < sets_.begin(s + 1); ++i)
                for (Eigen::Index k = 0; k < heads; ++k) {
                    const auto g = dy.row(s).segment(k * block, block);
                    dx_.row(i).segment(k * block, block) = w_(i, k) * g;
                    dw_(i, k) = g.dot(x_.row(i).segment(k * block, block));
                }
        return {dx_, dw_};
    }

private:
    Sets sets_;
    Matrix x_, w_, y_, dx_, dw_;
};
using WeightedSumPool = BasicWeightedSumPool<>;

}  // namespace r4d::nn

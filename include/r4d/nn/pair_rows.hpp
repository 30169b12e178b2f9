#pragma once
// PairRows: the pair embeddings [target | reference | union | geo] of a batch, one row per
// target-reference pair, described by column blocks instead of copied into one matrix. A block is
// dense (its own row per pair: union, geo-distance) or gathered (pair p reads row index[p] of a
// source that many pairs share: the target's and the reference's node embeddings).
//
// Why: the first layer of the attention and of the relative head is W [t | r | u | g] + b =
// W_t t + W_r r + W_u u + W_g g + b. PairProduct computes W_t t once per target and W_r r once per
// reference instead of once per pair, and nothing copies the P x 3328 pair matrix together.
// Results equal the materialised product up to float summation order.
//
// A PairRows holds views: the sources must outlive it (and any PairProduct that cached it).
#include <cstddef>
#include <span>
#include <type_traits>
#include <vector>

#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/linear.hpp"
#include "r4d/nn/sets.hpp"

namespace r4d::nn {

template <class = void>  // lazy: compiled only in the units that use it
class BasicPairRows {
public:
    using Source = Eigen::Map<const Matrix, 0, Eigen::OuterStride<>>;
    struct Block {
        // The source (a view; stored as plain fields because an Eigen::Map's assignment copies
        // values): gathered, one row per shared item; dense, one row per pair.
        const float* data = nullptr;
        Eigen::Index source_rows = 0, width = 0, stride = 0;
        std::span<const int> index;  // gathered: pair p reads source row index[p]
        bool gathered = false;
        Eigen::Index col = 0;  // first column of the block in the pair row
        Source source() const { return Source(data, source_rows, width, Eigen::OuterStride<>(stride)); }
        Eigen::Index row_of(Eigen::Index pair) const {
            return gathered ? index[static_cast<std::size_t>(pair)] : pair;
        }
    };

    explicit BasicPairRows(Eigen::Index pairs = 0) { reset(pairs); }
    // Drops the blocks (keeping capacity) for a batch of `pairs` pairs.
    void reset(Eigen::Index pairs) {
        require(pairs >= 0, "nn::PairRows", "negative pair count ", pairs);
        pairs_ = pairs;
        cols_ = 0;
        blocks_.clear();
    }

    // x: one row per pair (a row-major matrix or a block of rows of one).
    template <class Derived>
    void add_dense(const Eigen::DenseBase<Derived>& x) {
        require(x.rows() == pairs_, "nn::PairRows", "dense block ", shape_of(x), " for ", pairs_, " pairs");
        add(x, {}, false);
    }
    // Pair p reads source row index[p].
    template <class Derived>
    void add_gathered(const Eigen::DenseBase<Derived>& source, std::span<const int> index) {
        require(static_cast<Eigen::Index>(index.size()) == pairs_, "nn::PairRows", "gathered block: ", index.size(),
                " indices for ", pairs_, " pairs");
        for (std::size_t p = 0; p < index.size(); ++p)
            require(index[p] >= 0 && index[p] < source.rows(), "nn::PairRows", "gathered block: pair ", p,
                    " reads row ", index[p], " of a ", shape_of(source), " source");
        add(source, index, true);
    }

    Eigen::Index rows() const { return pairs_; }
    Eigen::Index cols() const { return cols_; }
    const std::vector<Block>& blocks() const { return blocks_; }

    // The whole pair matrix [rows x cols] (for tests, and for fusion policies of one's own that
    // want a plain matrix; PairGrads::add takes its gradient back).
    void materialise(Matrix& out) const {
        resize(out, pairs_, cols_);
        for (const Block& b : blocks_)
            for (Eigen::Index p = 0; p < pairs_; ++p) out.row(p).segment(b.col, b.width) = b.source().row(b.row_of(p));
    }
    Matrix dense() const {
        Matrix m;
        materialise(m);
        return m;
    }

private:
    template <class Derived>
    void add(const Eigen::DenseBase<Derived>& x, std::span<const int> index, bool gathered) {
        static_assert(std::remove_cvref_t<Derived>::IsRowMajor, "nn::PairRows: blocks must be row-major");
        require(x.cols() > 0, "nn::PairRows", "a block needs columns, got ", shape_of(x));
        require_finite(x, "nn::PairRows");
        const auto& d = x.derived();
        blocks_.push_back(Block{d.data(), d.rows(), d.cols(), d.outerStride(), index, gathered, cols_});
        cols_ += d.cols();
    }

    Eigen::Index pairs_ = 0, cols_ = 0;
    std::vector<Block> blocks_;
};
using PairRows = BasicPairRows<>;

// The gradient of a PairRows: one matrix per block, shaped like the block's source (a gathered
// block's rows sum the gradients of every pair that read them).
template <class = void>  // lazy: compiled only in the units that use it
class BasicPairGrads {
public:
    // Zeroed, one matrix per block of x (buffers are reused across batches).
    void reset(const PairRows& x) {
        grads_.resize(x.blocks().size());
        for (std::size_t i = 0; i < grads_.size(); ++i)
            set_zero(grads_[i], x.blocks()[i].source_rows, x.blocks()[i].width);
    }
    std::size_t size() const { return grads_.size(); }
    Matrix& operator[](std::size_t block) { return grads_[block]; }
    const Matrix& operator[](std::size_t block) const { return grads_[block]; }

    // Adds d, a gradient of the materialised pair matrix [rows x cols] of x.
    void add(const PairRows& x, const Matrix& d) {
        require(d.rows() == x.rows() && d.cols() == x.cols() && grads_.size() == x.blocks().size(), "nn::PairGrads::add",
                "gradient ", shape_of(d), " vs pairs ", shape_string(x.rows(), x.cols()));
        for (std::size_t i = 0; i < grads_.size(); ++i) {
            const auto& b = x.blocks()[i];
            for (Eigen::Index p = 0; p < x.rows(); ++p) grads_[i].row(b.row_of(p)) += d.row(p).segment(b.col, b.width);
        }
    }

private:
    std::vector<Matrix> grads_;
};
using PairGrads = BasicPairGrads<>;

// The first Linear of a network that reads pairs: y = x W^T + b with W split by the blocks'
// columns; a gathered block's product is computed once per source row and added to its pairs.
// The Linear stays the caller's (its parameter names are unchanged).
template <class = void>  // lazy: compiled only in the units that use it
class BasicPairProduct {
public:
    const Matrix& forward(const Linear& layer, const PairRows& x) {
        x_ = x;
        return product(layer, x, y_, z_);
    }

    // The per-call buffers of infer: one per thread.
    struct Scratch {
        Matrix y, z;
    };
    // forward without caching (thread-safe with one Scratch per thread). Returns s.y.
    static const Matrix& infer(const Linear& layer, const PairRows& x, Scratch& s) { return product(layer, x, s.y, s.z); }

    // Accumulates dL/dW, dL/db into the layer and each block's gradient into dx (reset on the same x).
    void backward(Linear& layer, const Matrix& dy, PairGrads& dx) {
        require(dy.rows() == x_.rows() && dy.cols() == layer.out_features() && dx.size() == x_.blocks().size(),
                "nn::PairProduct::backward", "upstream gradient ", shape_of(dy), " vs expected ",
                shape_string(x_.rows(), layer.out_features()));
        if (layer.has_bias()) layer.bias.grad.row(0) += dy.colwise().sum();
        for (std::size_t i = 0; i < x_.blocks().size(); ++i) {
            const auto& b = x_.blocks()[i];
            const auto wb = layer.weight.value.middleCols(b.col, b.width);
            auto gw = layer.weight.grad.middleCols(b.col, b.width);
            const double macs = 2.0 * double(b.source_rows) * double(b.width) * double(dy.cols());
            if (!b.gathered) {
                detail::eigen_product(macs, [&] {
                    gw.noalias() += dy.transpose() * b.source();
                    dx[i].noalias() += dy * wb;
                });
                continue;
            }
            set_zero(dz_, b.source_rows, dy.cols());
            for (Eigen::Index p = 0; p < x_.rows(); ++p) dz_.row(b.row_of(p)) += dy.row(p);
            detail::eigen_product(macs, [&] {
                gw.noalias() += dz_.transpose() * b.source();
                dx[i].noalias() += dz_ * wb;
            });
        }
    }

private:
    // y = x W^T + b block by block; z holds a gathered block's per-source product.
    static const Matrix& product(const Linear& layer, const PairRows& x, Matrix& y, Matrix& z) {
        require(x.cols() == layer.in_features(), "nn::PairProduct::forward", "pairs ", shape_string(x.rows(), x.cols()),
                " vs expected in=", layer.in_features());
        const Matrix& w = layer.weight.value;
        resize(y, x.rows(), layer.out_features());
        if (layer.has_bias()) y.rowwise() = layer.bias.value.row(0);
        else y.setZero();
        for (const auto& b : x.blocks()) {
            const auto wb = w.middleCols(b.col, b.width);
            const double macs = double(b.source_rows) * double(b.width) * double(w.rows());
            if (!b.gathered) {
                detail::eigen_product(macs, [&] { y.noalias() += b.source() * wb.transpose(); });
                continue;
            }
            detail::eigen_product(macs, [&] { z.noalias() = b.source() * wb.transpose(); });
            for (Eigen::Index p = 0; p < x.rows(); ++p) y.row(p) += z.row(b.row_of(p));
        }
        return y;
    }

    PairRows x_;
    Matrix y_, z_, dz_;
};
using PairProduct = BasicPairProduct<>;

// fused[s] = sum over the pairs p of set s of w[p] x[p]; an empty set gives a zero row.
template <class = void>  // lazy: compiled only in the units that use it
inline void weighted_sum(const PairRows& x, const Matrix& w, const Sets& sets, Matrix& fused) {
    constexpr const char* where = "nn::weighted_sum";
    require(w.rows() == x.rows() && w.cols() == 1, where, "weights ", shape_of(w), " for ", x.rows(), " pairs");
    require(sets.rows() == x.rows(), where, "sets cover ", sets.rows(), " rows, pairs are ", x.rows());
    require_finite(w, where);
    set_zero(fused, sets.count(), x.cols());
    for (Eigen::Index s = 0; s < sets.count(); ++s)
        for (Eigen::Index p = sets.begin(s); p < sets.begin(s + 1); ++p)
            for (const auto& b : x.blocks()) fused.row(s).segment(b.col, b.width) += w(p, 0) * b.source().row(b.row_of(p));
}

// Backward of weighted_sum: dx[p] += w[p] d_fused[s] (accumulated), dw[p] = d_fused[s] . x[p].
template <class = void>  // lazy: compiled only in the units that use it
inline void weighted_sum_backward(const PairRows& x, const Matrix& w, const Sets& sets, const Matrix& d_fused,
                                  PairGrads& dx, Matrix& dw) {
    require(d_fused.rows() == sets.count() && d_fused.cols() == x.cols() && dx.size() == x.blocks().size(),
            "nn::weighted_sum_backward", "upstream gradient ", shape_of(d_fused), " vs expected ",
            shape_string(sets.count(), x.cols()));
    set_zero(dw, x.rows(), 1);
    for (Eigen::Index s = 0; s < sets.count(); ++s)
        for (Eigen::Index p = sets.begin(s); p < sets.begin(s + 1); ++p)
            for (std::size_t i = 0; i < x.blocks().size(); ++i) {
                const auto& b = x.blocks()[i];
                const auto g = d_fused.row(s).segment(b.col, b.width);
                dx[i].row(b.row_of(p)) += w(p, 0) * g;
                dw(p, 0) += g.dot(b.source().row(b.row_of(p)));
            }
}

}  // namespace r4d::nn

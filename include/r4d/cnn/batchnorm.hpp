#pragma once
// BatchNorm2d on channels-last maps, with PyTorch's semantics.
//
// Training mode: normalise with the batch statistics over N*H*W (biased variance) and update the
// running statistics with momentum 0.1: running = (1 - m) * running + m * batch, where the
// running variance takes the unbiased batch variance (M / (M - 1)). Evaluation mode: normalise
// with the running statistics; backward still works there ("frozen" BatchNorm while the rest of
// a network trains). For inference, fold_into() bakes the evaluation affine into the preceding
// convolution, and this layer is skipped.
//
// Parameters, named as torchvision's: weight (gamma), bias (beta), and the buffers running_mean,
// running_var (frozen Parameters, never touched by optimisers). Each is [C], value [1 x C].
// num_batches_tracked is not kept (momentum is fixed), so loaders should allow it as unexpected.
// forward(x, relu = true) fuses the ReLU that follows most BatchNorms. Backward recomputes x-hat and
// the ReLU's mask from the kept input (a copy, or x itself with Keep::reference) rather than
// storing x-hat and reading the output: one map written and two read fewer a step, the same bits.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "r4d/cnn/conv2d.hpp"
#include "r4d/cnn/lanes.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/parameter.hpp"
#include "r4d/nn/threads.hpp"

namespace r4d::cnn {

template <class = void>  // lazy: compiled only in the units that use it
class BasicBatchNorm2d {
public:
    nn::Parameter weight, bias, running_mean, running_var;

    BasicBatchNorm2d() = default;
    explicit BasicBatchNorm2d(int channels, float eps = 1e-5f, float momentum = 0.1f)
        : weight(shape(channels), 1, channels), bias(shape(channels), 1, channels),
          running_mean(shape(channels), 1, channels, true), running_var(shape(channels), 1, channels, true),
          c_(channels),
          eps_(eps), momentum_(momentum) {
        require(channels > 0, "BatchNorm2d", "channel count ", channels, " must be positive");
        weight.value.setOnes();
        running_var.value.setOnes();
    }

    int channels() const { return c_; }
    float eps() const { return eps_; }

    template <class F>
    void visit_parameters(F&& f, const std::string& prefix = "") {
        f(nn::join(prefix, "weight"), weight);
        f(nn::join(prefix, "bias"), bias);
        f(nn::join(prefix, "running_mean"), running_mean);
        f(nn::join(prefix, "running_var"), running_var);
    }

    // true: batch statistics (and running-average updates); false: running statistics.
    void train(bool on) { training_ = on; }
    bool training() const { return training_; }

    // The evaluation-mode affine y = x * scale + shift.
    Vector eval_scale() const {
        return (weight.value.row(0).array() / (running_var.value.row(0).array() + eps_).sqrt()).transpose();
    }
    Vector eval_shift() const {
        return bias.value.row(0).transpose() - running_mean.value.row(0).transpose().cwiseProduct(eval_scale());
    }

    // Folds the evaluation affine into the convolution that feeds this layer.
    void fold_into(Conv2d& conv) const {
        require(conv.out_channels() == c_, "BatchNorm2d::fold_into", "convolution has ", conv.out_channels(),
                " output channels, BatchNorm has ", c_);
        conv.fold(eval_scale(), eval_shift());
    }
    // The same into a scratch of that convolution (its infer reads it): const.
    void fold_into(const Conv2d& conv, Conv2d::Scratch& s) const {
        require(conv.out_channels() == c_, "BatchNorm2d::fold_into", "convolution has ", conv.out_channels(),
                " output channels, BatchNorm has ", c_);
        conv.fold(eval_scale(), eval_shift(), s);
    }

    // keep: what backward reads of x (nn/keep.hpp): a copy, or x itself (Keep::reference), which
    // must then stay alive and unchanged until backward.
    const Tensor4& forward(const Tensor4& x, bool relu = false, Keep keep = Keep::copy) {
        require(x.shape(3) == static_cast<std::size_t>(c_), "BatchNorm2d::forward", "input ", shape_string(x),
                " has ", x.shape(3), " channels, expected ", c_);
        const long m = static_cast<long>(x.size() / c_);
        relu_ = relu;
        if (training_) {
            require(m > 1, "BatchNorm2d::forward", "training needs more than one value per channel, input ",
                    shape_string(x));
            // Two passes (the mean, then the squares about it), accumulated in double: M reaches 10^5.
            const Eigen::ArrayXd mean = channel_sums<1>(m, [&](long r0, long r1, auto& p) {
                lanes::for_lanes(c_, [&]<class F, class D>(int c0, F, D) {
                    D sum{};
                    for (long r = r0; r < r1; ++r) sum += lanes::widen(lanes::load<F>(x.data() + r * c_ + c0));
                    lanes::store(p[0] + c0, sum);
                });
            })[0] / double(m);
            const Eigen::ArrayXd var = channel_sums<1>(m, [&](long r0, long r1, auto& p) {
                lanes::for_lanes(c_, [&]<class F, class D>(int c0, F, D) {
                    const D mu = lanes::load<D>(mean.data() + c0);
                    D sum{};
                    for (long r = r0; r < r1; ++r) {
                        const D d = lanes::widen(lanes::load<F>(x.data() + r * c_ + c0)) - mu;
                        sum += d * d;
                    }
                    lanes::store(p[0] + c0, sum);
                });
            })[0] / double(m);
            assign(mean_, mean.cast<float>().matrix().transpose());
            assign(inv_std_, (var + eps_).rsqrt().cast<float>().matrix().transpose());
            running_mean.value.row(0) =
                (1.0f - momentum_) * running_mean.value.row(0) + momentum_ * mean_;
            running_var.value.row(0) = (1.0f - momentum_) * running_var.value.row(0) +
                                       momentum_ * (var * (double(m) / double(m - 1))).cast<float>().matrix().transpose();
        } else {
            assign(mean_, running_mean.value.row(0));
            assign(inv_std_, (running_var.value.row(0).array() + eps_).rsqrt().matrix());
        }
        input_.keep(x, keep);
        out_.resize(x.shape());
        // One pass over each block writes the output, with the ReLU; backward recomputes x-hat
        // (the same operations, so the same bits) from the kept input instead of reading a copy.
        for_row_blocks(m, [&](long r0, long r1) {
            lanes::for_lanes(c_, [&]<class F, class D>(int c0, F, D) {
                const Affine<F> a(*this, c0);
                for (long i = r0 * c_ + c0; i < r1 * c_; i += c_) {
                    const F y = a.output(a.normalized(x.data() + i));
                    lanes::store(out_.data() + i, relu ? lanes::relu(y) : y);
                }
            });
        });
        return out_;
    }

    // Accumulates weight.grad and bias.grad (unless frozen); returns dL/dx.
    const Tensor4& backward(const Tensor4& grad_out) {
        require(input_.held(), "BatchNorm2d::backward", "needs a forward that kept its input (not Keep::none) first");
        require(grad_out.shape() == out_.shape() && out_.size() > 0 && input().shape() == out_.shape(),
                "BatchNorm2d::backward", "gradient ", shape_string(grad_out),
                " does not match the last forward's output ", shape_string(out_));
        const long m = static_cast<long>(grad_out.size() / c_);
        const float* x = input().data();
        // dL/d(pre-ReLU): dy where the output is positive (the ReLU's backward, in each pass).
        const auto g = [&]<class F>(const Affine<F>& a, F xh, long i) {
            const F dy = lanes::load<F>(grad_out.data() + i);
            return relu_ ? lanes::where_positive(a.output(xh), dy) : dy;
        };
        const auto sums = channel_sums<2>(m, [&](long r0, long r1, auto& p) {
            lanes::for_lanes(c_, [&]<class F, class D>(int c0, F, D) {
                const Affine<F> a(*this, c0);
                D sum{}, sum_xhat{};
                for (long i = r0 * c_ + c0; i < r1 * c_; i += c_) {
                    const F xh = a.normalized(x + i);
                    const D dy = lanes::widen(g(a, xh, i));
                    sum += dy;
                    sum_xhat += dy * lanes::widen(xh);
                }
                lanes::store(p[0] + c0, sum);
                lanes::store(p[1] + c0, sum_xhat);
            });
        });
        const Eigen::ArrayXd &sum_dy = sums[0], &sum_dy_xhat = sums[1];
        if (!weight.frozen) weight.grad.row(0) += sum_dy_xhat.cast<float>().matrix().transpose();
        if (!bias.frozen) bias.grad.row(0) += sum_dy.cast<float>().matrix().transpose();

        dx_.resize(grad_out.shape());
        const RowVector k = weight.value.row(0).cwiseProduct(inv_std_);
        // In training the batch statistics depend on x too; frozen statistics do not (means 0).
        const auto mean_of = [&](const Eigen::ArrayXd& sum) {
            return training_ ? RowVector((sum / double(m)).cast<float>().matrix().transpose()) : RowVector::Zero(c_);
        };
        const RowVector mean_dy = mean_of(sum_dy), mean_dy_xhat = mean_of(sum_dy_xhat);
        for_row_blocks(m, [&](long r0, long r1) {
            lanes::for_lanes(c_, [&]<class F, class D>(int c0, F, D) {
                const Affine<F> a(*this, c0);
                const F mdy = lanes::load<F>(mean_dy.data() + c0), mdx = lanes::load<F>(mean_dy_xhat.data() + c0),
                        kk = lanes::load<F>(k.data() + c0);
                for (long i = r0 * c_ + c0; i < r1 * c_; i += c_) {
                    const F xh = a.normalized(x + i);
                    lanes::store(dx_.data() + i, ((g(a, xh, i) - mdy) - xh * mdx) * kk);
                }
            });
        });
        return dx_;
    }

    const Tensor4& output() const { return out_; }

private:
    static std::vector<std::int64_t> shape(int channels) { return {channels}; }

    // The normalisation and affine of the channels from c0 that F holds: one definition for the
    // forward and for backward's recomputation, so both give the same bits.
    template <class F>
    struct Affine {
        F mu, inv, gamma, beta;
        Affine(const BasicBatchNorm2d& bn, int c0)
            : mu(lanes::load<F>(bn.mean_.data() + c0)), inv(lanes::load<F>(bn.inv_std_.data() + c0)),
              gamma(lanes::load<F>(bn.weight.value.data() + c0)), beta(lanes::load<F>(bn.bias.value.data() + c0)) {}
        F normalized(const float* x) const { return (lanes::load<F>(x) - mu) * inv; }
        F output(F xh) const { return xh * gamma + beta; }
    };

    const Tensor4& input() const { return input_.get(); }

    // The passes run over fixed blocks of rows (pixels), split across the calling thread's
    // threads (nn::parallel_blocks); the block size does not depend on the thread count.
    static constexpr long block_rows = 256;
    static long blocks(long m) { return (m + block_rows - 1) / block_rows; }
    template <class F>
    static void for_row_blocks(long m, F&& f) {
        nn::parallel_blocks(blocks(m), [&](long b) { f(b * block_rows, std::min(m, (b + 1) * block_rows)); });
    }
    // N sums per channel over the rows, of what add(r0, r1, partial) stores for each block
    // (partial[k] + c: its sum k of channel c), in double: one partial per block, added in block
    // order (the same bits on any thread count). The partials live in one buffer kept between
    // calls: a stem's map has hundreds of blocks, each of which was N allocations. add stores
    // every sum of every channel, so the buffer needs no clearing.
    template <std::size_t N, class Add>
    std::array<Eigen::ArrayXd, N> channel_sums(long m, Add&& add) {
        const std::size_t per_block = N * std::size_t(c_);
        partials_.resize(std::size_t(blocks(m)) * per_block);
        for_row_blocks(m, [&](long r0, long r1) {
            double* block = partials_.data() + std::size_t(r0 / block_rows) * per_block;
            std::array<double*, N> p;
            for (std::size_t k = 0; k < N; ++k) p[k] = block + k * std::size_t(c_);
            add(r0, r1, p);
        });
        std::array<Eigen::ArrayXd, N> sum;
        sum.fill(Eigen::ArrayXd::Zero(c_));
        for (std::size_t b = 0; b < partials_.size(); b += per_block)
            for (std::size_t k = 0; k < N; ++k)
                sum[k] += Eigen::Map<const Eigen::ArrayXd>(partials_.data() + b + k * std::size_t(c_), c_);
        return sum;
    }

    int c_ = 0;
    float eps_ = 1e-5f, momentum_ = 0.1f;
    bool training_ = false, relu_ = false;
    RowVector mean_, inv_std_;
    nn::KeptInput<Tensor4> input_;  // for backward
    Tensor4 out_, dx_;
    std::vector<double> partials_;       // channel_sums' per-block sums
};
using BatchNorm2d = BasicBatchNorm2d<>;

}  // namespace r4d::cnn

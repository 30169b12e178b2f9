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
// forward(x, relu = true) fuses the ReLU that follows most BatchNorms.
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "r4d/cnn/conv2d.hpp"
#include "r4d/core/error.hpp"
#include "r4d/core/tensor.hpp"
#include "r4d/nn/parameter.hpp"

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

    const Tensor4& forward(const Tensor4& x, bool relu = false) {
        require(x.shape(3) == static_cast<std::size_t>(c_), "BatchNorm2d::forward", "input ", shape_string(x),
                " has ", x.shape(3), " channels, expected ", c_);
        const Eigen::Index m = static_cast<Eigen::Index>(x.size() / c_);
        ConstMatrixMap xm(x.data(), m, c_);
        relu_ = relu;
        if (training_) {
            require(m > 1, "BatchNorm2d::forward", "training needs more than one value per channel, input ",
                    shape_string(x));
            // Statistics accumulated in double: M reaches 10^5 and more.
            Eigen::ArrayXd sum = Eigen::ArrayXd::Zero(c_), sq = Eigen::ArrayXd::Zero(c_);
            for (Eigen::Index r = 0; r < m; ++r) sum += xm.row(r).transpose().cast<double>().array();
            const Eigen::ArrayXd mean = sum / double(m);
            for (Eigen::Index r = 0; r < m; ++r)
                sq += (xm.row(r).transpose().cast<double>().array() - mean).square();
            const Eigen::ArrayXd var = sq / double(m);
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
        xhat_.resize(x.shape());
        out_.resize(x.shape());
        MatrixMap xh(xhat_.data(), m, c_), y(out_.data(), m, c_);
        xh = (xm.rowwise() - mean_).array().rowwise() * inv_std_.array();
        y = (xh.array().rowwise() * weight.value.row(0).array()).rowwise() + bias.value.row(0).array();
        if (relu) y = y.cwiseMax(0.0f);
        return out_;
    }

    // Accumulates weight.grad and bias.grad (unless frozen); returns dL/dx.
    const Tensor4& backward(const Tensor4& grad_out) {
        require(grad_out.shape() == out_.shape() && out_.size() > 0, "BatchNorm2d::backward", "gradient ",
                shape_string(grad_out), " does not match the last forward's output ", shape_string(out_));
        const Eigen::Index m = static_cast<Eigen::Index>(grad_out.size() / c_);
        const float* g = grad_out.data();
        if (relu_) {  // dL/d(pre-ReLU) = dy where the output is positive
            masked_.resize(grad_out.shape());
            for (std::size_t i = 0; i < grad_out.size(); ++i) masked_.data()[i] = out_.data()[i] > 0.0f ? g[i] : 0.0f;
            g = masked_.data();
        }
        ConstMatrixMap dy(g, m, c_), xh(xhat_.data(), m, c_);
        Eigen::ArrayXd sum_dy = Eigen::ArrayXd::Zero(c_), sum_dy_xhat = Eigen::ArrayXd::Zero(c_);
        for (Eigen::Index r = 0; r < m; ++r) {
            const Eigen::ArrayXd d = dy.row(r).transpose().cast<double>().array();
            sum_dy += d;
            sum_dy_xhat += d * xh.row(r).transpose().cast<double>().array();
        }
        if (!weight.frozen) weight.grad.row(0) += sum_dy_xhat.cast<float>().matrix().transpose();
        if (!bias.frozen) bias.grad.row(0) += sum_dy.cast<float>().matrix().transpose();

        dx_.resize(grad_out.shape());
        MatrixMap dx(dx_.data(), m, c_);
        const RowVector k = weight.value.row(0).cwiseProduct(inv_std_);
        if (training_) {  // the batch statistics depend on x too
            const RowVector mean_dy = (sum_dy / double(m)).cast<float>().matrix().transpose();
            const RowVector mean_dy_xhat = (sum_dy_xhat / double(m)).cast<float>().matrix().transpose();
            dx = ((dy.rowwise() - mean_dy).array() - xh.array().rowwise() * mean_dy_xhat.array()).rowwise() *
                 k.array();
        } else {
            dx = dy.array().rowwise() * k.array();
        }
        return dx_;
    }

    const Tensor4& output() const { return out_; }

private:
    static std::vector<std::int64_t> shape(int channels) { return {channels}; }

    int c_ = 0;
    float eps_ = 1e-5f, momentum_ = 0.1f;
    bool training_ = false, relu_ = false;
    RowVector mean_, inv_std_;
    Tensor4 xhat_, out_, masked_, dx_;
};
using BatchNorm2d = BasicBatchNorm2d<>;

}  // namespace r4d::cnn

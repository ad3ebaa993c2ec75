// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn/layers: the residual block of RAFT's and DROID-SLAM's BasicEncoder.
#pragma once

#include <optional>
#include <string>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/layers/conv2d.hpp"
#include "flowslam/nn/layers/norm.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// `ResidualBlock(in, out, norm, stride)` of RAFT/DROID-SLAM (`core/extractor.py`, `droid_slam/modules/extractor.py`):
///   y = ReLU(norm(conv3×3/s(x))),  y = ReLU(norm(conv3×3(y))),  out = ReLU(x' + y),
/// with x' = norm(conv1×1/s(x)) (the `downsample.0` convolution) when s ≠ 1, else x' = x. `norm` is instance
/// normalisation or the identity. Every convolution has a bias.
template <class S>
class ResidualBlock {
 public:
  ResidualBlock() = default;
  ResidualBlock(Conv2d<S> conv1, Conv2d<S> conv2, std::optional<Conv2d<S>> downsample, NormKind norm)
      : conv1_(std::move(conv1)), conv2_(std::move(conv2)), downsample_(std::move(downsample)), norm_(norm) {
    if (conv2_.in_channels() != conv1_.out_channels() || conv2_.out_channels() != conv1_.out_channels())
      throw Error("ResidualBlock: conv2 must map conv1's channels to themselves");
    if (!downsample_ && (conv1_.options().stride != 1 || conv1_.in_channels() != conv1_.out_channels()))
      throw Error("ResidualBlock: a block that changes size or channels needs a downsample convolution");
    if (norm_ == NormKind::kNone) {  // fuse the ReLUs into the convolutions
      conv1_ = with_activation(conv1_, Activation::kRelu);
      conv2_ = with_activation(conv2_, Activation::kRelu);
    }
  }

  /// Loads `<prefix>.conv1`, `<prefix>.conv2` and, when stride ≠ 1, `<prefix>.downsample.0` (DROID's names).
  [[nodiscard]] static ResidualBlock load(const SafeTensors& file, const std::string& prefix, Index in_planes,
                                          Index planes, int stride, NormKind norm) {
    Conv2d<S> c1 = Conv2d<S>::load(file, prefix + ".conv1", {planes, in_planes, 3, 3}, {.stride = stride, .padding = 1});
    Conv2d<S> c2 = Conv2d<S>::load(file, prefix + ".conv2", {planes, planes, 3, 3}, {.stride = 1, .padding = 1});
    std::optional<Conv2d<S>> down;
    if (stride != 1)
      down = Conv2d<S>::load(file, prefix + ".downsample.0", {planes, in_planes, 1, 1}, {.stride = stride, .padding = 0});
    return ResidualBlock(std::move(c1), std::move(c2), std::move(down), norm);
  }

  [[nodiscard]] Index in_channels() const noexcept { return conv1_.in_channels(); }
  [[nodiscard]] Index out_channels() const noexcept { return conv1_.out_channels(); }
  [[nodiscard]] std::array<Index, 2> output_size(Index h, Index w) const { return conv1_.output_size(h, w); }
  [[nodiscard]] double flops(Index h, Index w) const {
    const auto [ho, wo] = output_size(h, w);
    return conv1_.flops(h, w) + conv2_.flops(ho, wo) + (downsample_ ? downsample_->flops(h, w) : 0.0);
  }

  /// out = block(in); `in` and `out` must not overlap. Intermediates come from the workspace arena.
  void forward(ConstTensorView3<S> in, Tensor3<S>& out, Workspace<S>& ws) const {
    const auto [ho, wo] = output_size(in.dimension(1), in.dimension(2));
    ensure_shape(out, out_channels(), ho, wo);
    forward_raw(in.data(), in.dimension(1), in.dimension(2), out.data(), ws);
  }

  void forward_raw(const S* in, Index h, Index w, S* out, Workspace<S>& ws) const {
    const auto [ho, wo] = output_size(h, w);
    const Index c = out_channels();
    const Index n = c * ho * wo;
    typename Workspace<S>::Frame frame(ws);
    S* y = frame.alloc(static_cast<std::size_t>(n));
    conv1_.forward_raw(in, h, w, y, ws);
    normalize(y, c, ho * wo, Activation::kRelu, ws);
    conv2_.forward_raw(y, ho, wo, out, ws);
    normalize(out, c, ho * wo, Activation::kRelu, ws);
    const S* shortcut = in;
    if (downsample_) {
      S* x = frame.alloc(static_cast<std::size_t>(n));
      downsample_->forward_raw(in, h, w, x, ws);
      normalize(x, c, ho * wo, Activation::kNone, ws);
      shortcut = x;
    }
    Eigen::Map<Eigen::Array<S, Eigen::Dynamic, 1>> o(out, n);
    o = (o + Eigen::Map<const Eigen::Array<S, Eigen::Dynamic, 1>>(shortcut, n)).max(S(0));
  }

 private:
  static Conv2d<S> with_activation(const Conv2d<S>& c, Activation a) {
    Conv2dOptions o = c.options();
    o.activation = a;
    return Conv2d<S>(c.weight(), c.bias(), o);
  }
  void normalize(S* p, Index c, Index hw, Activation act, Workspace<S>& ws) const {
    if (norm_ == NormKind::kInstance) instance_norm_inplace(p, c, hw, act, kInstanceNormEps, ws.pool());
    // kNone: a ReLU was fused into the convolution (the shortcut conv has none).
  }

  Conv2d<S> conv1_;
  Conv2d<S> conv2_;
  std::optional<Conv2d<S>> downsample_;
  NormKind norm_ = NormKind::kNone;
};

FLOWSLAM_END_NAMESPACE

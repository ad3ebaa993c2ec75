// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn: DROID-SLAM's BasicEncoder (fnet / cnet) built from the nn/ layers, its input normalisation and
// the context split.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/layers/activations.hpp"
#include "flowslam/nn/layers/conv2d.hpp"
#include "flowslam/nn/layers/norm.hpp"
#include "flowslam/nn/layers/residual_block.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// DROID-SLAM's `BasicEncoder` (Teed & Deng, NeurIPS 2021; `droid_slam/modules/extractor.py`, DIM = 32):
///
/// | stage  | layers                                              | output          |
/// |--------|-----------------------------------------------------|-----------------|
/// | stem   | conv 7×7/2 3→32 (pad 3), norm, ReLU                  | 32 × H/2 × W/2  |
/// | layer1 | ResidualBlock(32→32, s1) × 2                         | 32 × H/2 × W/2  |
/// | layer2 | ResidualBlock(32→64, s2), ResidualBlock(64→64)       | 64 × H/4 × W/4  |
/// | layer3 | ResidualBlock(64→128, s2), ResidualBlock(128→128)    | 128 × H/8 × W/8 |
/// | out    | conv 1×1 128→D                                       | D × H/8 × W/8   |
///
/// fnet: D = 128 with instance norm (the matching features); cnet: D = 256 with no norm (split by `split_context`
/// into the GRU's initial state and its context). Tensor names are DROID's (`conv1.weight`, `layer2.0.downsample.0.bias`,
/// ...). For sizes that are not multiples of 8 every stride-2 stage gives ⌈size/2⌉.
///
/// `forward` keeps the stage outputs of the last call (`stem()`, `layer1()`, ...), so an encoder instance is used
/// by one thread at a time; its buffers are reused, so repeated calls at one image size do not allocate.
template <class S>
class BasicEncoder {
 public:
  static constexpr Index kDim = 32;

  BasicEncoder() = default;

  /// Builds the encoder from DROID's tensors; the output dimension D is read from `conv2.weight`.
  [[nodiscard]] static BasicEncoder load(const SafeTensors& file, NormKind norm) {
    BasicEncoder e;
    e.norm_ = norm;
    const SafeTensorInfo& head = file.info("conv2.weight");
    if (head.shape.size() != 4 || head.shape[0] < 1)
      throw Error(file.source() + ": tensor 'conv2.weight' has shape " + detail::shape_text(head.shape) +
                  ", expected [D, 128, 1, 1]");
    const Index d = head.shape[0];
    const Activation stem_act = norm == NormKind::kNone ? Activation::kRelu : Activation::kNone;
    e.conv1_ = Conv2d<S>::load(file, "conv1", {kDim, 3, 7, 7}, {.stride = 2, .padding = 3, .activation = stem_act});
    e.layer1_0_ = ResidualBlock<S>::load(file, "layer1.0", kDim, kDim, 1, norm);
    e.layer1_1_ = ResidualBlock<S>::load(file, "layer1.1", kDim, kDim, 1, norm);
    e.layer2_0_ = ResidualBlock<S>::load(file, "layer2.0", kDim, 2 * kDim, 2, norm);
    e.layer2_1_ = ResidualBlock<S>::load(file, "layer2.1", 2 * kDim, 2 * kDim, 1, norm);
    e.layer3_0_ = ResidualBlock<S>::load(file, "layer3.0", 2 * kDim, 4 * kDim, 2, norm);
    e.layer3_1_ = ResidualBlock<S>::load(file, "layer3.1", 4 * kDim, 4 * kDim, 1, norm);
    e.conv2_ = Conv2d<S>::load(file, "conv2", {d, 4 * kDim, 1, 1}, {});
    return e;
  }
  [[nodiscard]] static BasicEncoder load(const std::filesystem::path& path, NormKind norm) {
    return load(SafeTensors::load(path), norm);
  }

  [[nodiscard]] Index output_dim() const noexcept { return conv2_.out_channels(); }
  [[nodiscard]] NormKind norm() const noexcept { return norm_; }

  /// Output (D, H/8, W/8) for a normalised (3, H, W) image (see `droid_normalize_rgb8`).
  void forward(ConstTensorView3<S> image, Tensor3<S>& out, Workspace<S>& ws) {
    if (image.dimension(0) != 3) throw Error("BasicEncoder: the input must have 3 channels, got " + shape_string(image));
    const auto [h2, w2] = conv1_.output_size(image.dimension(1), image.dimension(2));
    ensure_shape(stem_, kDim, h2, w2);
    conv1_.forward_raw(image.data(), image.dimension(1), image.dimension(2), stem_.data(), ws);
    if (norm_ == NormKind::kInstance)
      instance_norm_inplace(stem_.data(), kDim, h2 * w2, Activation::kRelu, kInstanceNormEps, ws.pool());
    layer1_0_.forward(cview(stem_), tmp1_, ws);
    layer1_1_.forward(cview(tmp1_), layer1_, ws);
    layer2_0_.forward(cview(layer1_), tmp2_, ws);
    layer2_1_.forward(cview(tmp2_), layer2_, ws);
    layer3_0_.forward(cview(layer2_), tmp3_, ws);
    layer3_1_.forward(cview(tmp3_), layer3_, ws);
    conv2_.forward(cview(layer3_), out, ws);
  }

  /// Stage outputs of the last `forward` (DROID's `intermediate.*` test-vector tensors).
  [[nodiscard]] const Tensor3<S>& stem() const noexcept { return stem_; }
  [[nodiscard]] const Tensor3<S>& layer1() const noexcept { return layer1_; }
  [[nodiscard]] const Tensor3<S>& layer2() const noexcept { return layer2_; }
  [[nodiscard]] const Tensor3<S>& layer3() const noexcept { return layer3_; }

  /// Convolution FLOPs (2 × multiply–adds) for an H × W image.
  [[nodiscard]] double flops(Index h, Index w) const {
    const auto [h2, w2] = conv1_.output_size(h, w);
    const auto [h4, w4] = layer2_0_.output_size(h2, w2);
    const auto [h8, w8] = layer3_0_.output_size(h4, w4);
    return conv1_.flops(h, w) + layer1_0_.flops(h2, w2) + layer1_1_.flops(h2, w2) + layer2_0_.flops(h2, w2) +
           layer2_1_.flops(h4, w4) + layer3_0_.flops(h4, w4) + layer3_1_.flops(h8, w8) + conv2_.flops(h8, w8);
  }

 private:
  NormKind norm_ = NormKind::kInstance;
  Conv2d<S> conv1_;
  ResidualBlock<S> layer1_0_, layer1_1_, layer2_0_, layer2_1_, layer3_0_, layer3_1_;
  Conv2d<S> conv2_;
  Tensor3<S> stem_, tmp1_, layer1_, tmp2_, layer2_, tmp3_, layer3_;
};

/// ImageNet channel statistics DROID-SLAM normalises with (`droid_net.py`, `motion_filter.py`), R, G, B.
inline constexpr std::array<float, 3> kDroidMeanRgb{0.485f, 0.456f, 0.406f};
inline constexpr std::array<float, 3> kDroidStdRgb{0.229f, 0.224f, 0.225f};

/// DROID's input: (v/255 − mean_c)/std_c per channel, computed in float as PyTorch does. `rgb` is H×W interleaved
/// 8-bit RGB (note: OpenCV images are BGR; DROID reorders them to RGB) with `row_stride` bytes per row (0 = 3·w).
template <class S>
inline void droid_normalize_rgb8(const std::uint8_t* rgb, Index h, Index w, Tensor3<S>& out, Index row_stride = 0) {
  if (row_stride == 0) row_stride = 3 * w;
  ensure_shape(out, 3, h, w);
  for (Index c = 0; c < 3; ++c)
    for (Index y = 0; y < h; ++y)
      for (Index x = 0; x < w; ++x) {
        const float v = static_cast<float>(rgb[y * row_stride + 3 * x + c]) / 255.0f;
        out(c, y, x) = static_cast<S>((v - kDroidMeanRgb[static_cast<std::size_t>(c)]) / kDroidStdRgb[static_cast<std::size_t>(c)]);
      }
}

/// A grey 8-bit image replicated into R, G and B, then normalised as `droid_normalize_rgb8` (how the
/// grayscale images of the paper feed DROID's 3-channel encoders).
template <class S>
inline void droid_normalize_gray8(const std::uint8_t* gray, Index h, Index w, Tensor3<S>& out, Index row_stride = 0) {
  if (row_stride == 0) row_stride = w;
  ensure_shape(out, 3, h, w);
  for (Index c = 0; c < 3; ++c)
    for (Index y = 0; y < h; ++y)
      for (Index x = 0; x < w; ++x) {
        const float v = static_cast<float>(gray[y * row_stride + x]) / 255.0f;
        out(c, y, x) = static_cast<S>((v - kDroidMeanRgb[static_cast<std::size_t>(c)]) / kDroidStdRgb[static_cast<std::size_t>(c)]);
      }
}

/// DROID's cnet split (`droid_net.py`): net = tanh(channels [0, D/2)) (the GRU's initial hidden state) and
/// inp = ReLU(channels [D/2, D)) (its context input).
template <class S>
inline void split_context(ConstTensorView3<S> cnet_out, Tensor3<S>& net, Tensor3<S>& inp) {
  const Index d = cnet_out.dimension(0);
  if (d % 2 != 0) throw Error("split_context: odd channel count " + shape_string(cnet_out));
  const Index h = cnet_out.dimension(1);
  const Index w = cnet_out.dimension(2);
  const Index half = d / 2 * h * w;
  ensure_shape(net, d / 2, h, w);
  ensure_shape(inp, d / 2, h, w);
  std::copy(cnet_out.data(), cnet_out.data() + half, net.data());
  std::copy(cnet_out.data() + half, cnet_out.data() + 2 * half, inp.data());
  apply_activation(Activation::kTanh, net);
  apply_activation(Activation::kRelu, inp);
}

FLOWSLAM_END_NAMESPACE

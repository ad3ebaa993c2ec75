// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn: the convolutional GRU cell of RAFT and DROID-SLAM.
#pragma once

#include <algorithm>
#include <string>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/layers/activations.hpp"
#include "flowslam/nn/layers/conv2d.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A convolutional GRU cell, RAFT's `ConvGRU` (Teed & Deng, "RAFT", ECCV 2020, §3.3 and `core/update.py`; DROID-SLAM
/// `modules/gru.py` without its global-context term):
///
///   z  = σ(conv_z([h, x])),   r = σ(conv_r([h, x])),
///   q  = tanh(conv_q([r ⊙ h, x])),
///   h' = (1 − z) ⊙ h + z ⊙ q,
///
/// where [·,·] concatenates channels (h first) and each convolution maps hidden + input channels to hidden ones with
/// stride 1 and "same" padding. conv_z and conv_r share one im2col and one GEMM (their weights are stacked at
/// construction); the sigmoid and tanh are fused into the convolution tiles. The temporaries ([h, x], z|r, q) come
/// from the workspace arena, so a loop of `step` calls allocates nothing after its first iteration.
template <class S>
class ConvGru {
 public:
  ConvGru() = default;

  /// `convz`, `convr`, `convq`: (hidden, hidden + input, k, k) weights with biases, "same" padding, stride 1.
  ConvGru(const Conv2d<S>& convz, const Conv2d<S>& convr, const Conv2d<S>& convq) {
    const Index hd = convz.out_channels();
    for (const Conv2d<S>* c : {&convz, &convr, &convq}) {
      const Conv2dOptions& o = c->options();
      if (c->out_channels() != hd || c->in_channels() != convz.in_channels() || c->in_channels() <= hd)
        throw Error("ConvGru: conv_z, conv_r, conv_q must all map hidden + input channels to hidden channels");
      if (c->kernel_h() != convz.kernel_h() || c->kernel_w() != convz.kernel_w() || o.stride != 1 || o.groups != 1 ||
          c->kernel_h() != c->kernel_w() || 2 * o.padding != o.dilation * (c->kernel_h() - 1))
        throw Error("ConvGru: the three convolutions need one square kernel, stride 1, groups 1 and 'same' padding");
      if (!c->has_bias()) throw Error("ConvGru: the convolutions need biases");
    }
    hidden_ = hd;
    input_ = convz.in_channels() - hd;
    const Index k = convz.kernel_h();
    const Index kin = hidden_ + input_;
    Tensor4<S> wzr(2 * hidden_, kin, k, k);
    Tensor1<S> bzr(2 * hidden_);
    const Index per = kin * k * k * hidden_;
    std::copy(convz.weight().data(), convz.weight().data() + per, wzr.data());
    std::copy(convr.weight().data(), convr.weight().data() + per, wzr.data() + per);
    std::copy(convz.bias().data(), convz.bias().data() + hidden_, bzr.data());
    std::copy(convr.bias().data(), convr.bias().data() + hidden_, bzr.data() + hidden_);
    Conv2dOptions o = convz.options();
    o.activation = Activation::kSigmoid;
    zr_ = Conv2d<S>(std::move(wzr), std::move(bzr), o);
    o = convq.options();
    o.activation = Activation::kTanh;
    q_ = Conv2d<S>(convq.weight(), convq.bias(), o);
  }

  /// Loads `<prefix>.convz`, `<prefix>.convr`, `<prefix>.convq` (RAFT's names), each (hidden, hidden + input, k, k).
  [[nodiscard]] static ConvGru load(const SafeTensors& file, const std::string& prefix, Index hidden, Index input,
                                    Index kernel = 3) {
    const std::array<Index, 4> shape{hidden, hidden + input, kernel, kernel};
    const Conv2dOptions o{.stride = 1, .padding = static_cast<int>(kernel / 2)};
    const Conv2d<S> z = Conv2d<S>::load(file, prefix + ".convz", shape, o);  // in this order, so the first bad
    const Conv2d<S> r = Conv2d<S>::load(file, prefix + ".convr", shape, o);  // tensor is the one reported
    const Conv2d<S> q = Conv2d<S>::load(file, prefix + ".convq", shape, o);
    return ConvGru(z, r, q);
  }

  [[nodiscard]] Index hidden_dim() const noexcept { return hidden_; }
  [[nodiscard]] Index input_dim() const noexcept { return input_; }
  [[nodiscard]] double flops(Index h, Index w) const { return zr_.flops(h, w) + q_.flops(h, w); }

  /// One update, h ← GRU(h, x), in place; h is (hidden, H, W), x is (input, H, W).
  void step(Tensor3<S>& h, ConstTensorView3<S> x, Workspace<S>& ws) const {
    if (h.dimension(0) != hidden_ || x.dimension(0) != input_ || h.dimension(1) != x.dimension(1) ||
        h.dimension(2) != x.dimension(2))
      throw Error("ConvGru::step: h " + shape_string(h) + " and x " + shape_string(x) + " do not fit hidden = " +
                  std::to_string(hidden_) + ", input = " + std::to_string(input_));
    step_raw(h.data(), x.data(), h.dimension(1), h.dimension(2), ws);
  }

  /// The same on raw buffers.
  void step_raw(S* h, const S* x, Index height, Index width, Workspace<S>& ws) const {
    const Index n = height * width;
    const Index hn = hidden_ * n;
    typename Workspace<S>::Frame frame(ws);
    S* hx = frame.alloc(static_cast<std::size_t>((hidden_ + input_) * n));
    S* zr = frame.alloc(static_cast<std::size_t>(2 * hn));
    S* q = frame.alloc(static_cast<std::size_t>(hn));
    std::copy(h, h + hn, hx);
    std::copy(x, x + input_ * n, hx + hn);
    zr_.forward_raw(hx, height, width, zr, ws);  // z = zr[0, hn), r = zr[hn, 2hn)
    using Arr = Eigen::Array<S, Eigen::Dynamic, 1>;
    Eigen::Map<const Arr> hm(h, hn);
    Eigen::Map<const Arr> z(zr, hn);
    Eigen::Map<const Arr> r(zr + hn, hn);
    Eigen::Map<Arr>(hx, hn) = r * hm;  // [r ⊙ h, x]
    q_.forward_raw(hx, height, width, q, ws);
    Eigen::Map<Arr> hout(h, hn);
    hout = (S(1) - z) * hout + z * Eigen::Map<const Arr>(q, hn);
  }

 private:
  Index hidden_ = 0;
  Index input_ = 0;
  Conv2d<S> zr_;
  Conv2d<S> q_;
};

FLOWSLAM_END_NAMESPACE

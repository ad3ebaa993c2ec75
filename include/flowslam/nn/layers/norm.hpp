// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn/layers: instance normalisation (torch.nn.InstanceNorm2d, no affine parameters, no running stats).
#pragma once

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

#include "flowslam/nn/layers/activations.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// How a block normalises its convolutions: DROID-SLAM's `norm_fn` "instance" (fnet) or "none" (cnet).
enum class NormKind { kNone, kInstance };

/// InstanceNorm2d's default ε (PyTorch).
inline constexpr double kInstanceNormEps = 1e-5;

namespace detail {
/// Σ over n values in blocks: each block of 4096 summed by Eigen's vectorised reduction in S, the block sums
/// accumulated in double (accurate for float maps of any size, and as fast as a plain float sum).
template <class S, class F>
inline double blocked_sum(const S* p, Index n, F&& term) {
  constexpr Index kBlock = 4096;
  double total = 0.0;
  for (Index b = 0; b < n; b += kBlock) {
    const Index len = std::min(kBlock, n - b);
    total += static_cast<double>(term(Eigen::Map<const Eigen::Array<S, Eigen::Dynamic, 1>>(p + b, len)));
  }
  return total;
}
}  // namespace detail

/// Instance normalisation of `c` channels of `hw` values each, in place, then `act`:
/// x ← act((x − μ_c) / √(σ²_c + ε)) with the biased (population) variance σ²_c over the channel, computed from the
/// input itself also at inference (InstanceNorm2d with track_running_stats = False). One task per channel.
template <class S>
inline void instance_norm_inplace(S* data, Index c, Index hw, Activation act = Activation::kNone,
                                  double eps = kInstanceNormEps, ThreadPool* pool = nullptr) {
  parallel_for(pool, c, [&](std::int64_t ch, int) {
    S* p = data + ch * hw;
    const double mean = detail::blocked_sum(p, hw, [](const auto& a) { return a.sum(); }) / static_cast<double>(hw);
    const S m = static_cast<S>(mean);
    const double var =
        detail::blocked_sum(p, hw, [m](const auto& a) { return (a - m).square().sum(); }) / static_cast<double>(hw);
    const S inv_std = static_cast<S>(1.0 / std::sqrt(var + eps));
    Eigen::Map<Eigen::Array<S, Eigen::Dynamic, 1>> a(p, hw);
    if (act == Activation::kRelu) {
      a = ((a - m) * inv_std).max(S(0));
    } else {
      a = (a - m) * inv_std;
      apply_activation(act, p, hw);
    }
  });
}

/// Instance normalisation of a (C, H, W) map in place.
template <class S>
inline void instance_norm_inplace(Tensor3<S>& t, Activation act = Activation::kNone, double eps = kInstanceNormEps,
                                  ThreadPool* pool = nullptr) {
  instance_norm_inplace(t.data(), t.dimension(0), t.dimension(1) * t.dimension(2), act, eps, pool);
}

FLOWSLAM_END_NAMESPACE

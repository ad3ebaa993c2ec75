// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn/layers: average pooling (torch.nn.functional.avg_pool2d without padding).
#pragma once

#include <algorithm>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {
/// avg_pool2d on raw buffers: in (C, H, W) → out (C, Ho, Wo), Ho = ⌊(H − k)/s⌋ + 1 (floor mode, no padding, so
/// every window is full and the divisor is k²). The window is summed row by row, then divided, as PyTorch does.
template <class S>
inline void avg_pool2d_raw(const S* in, Index c, Index h, Index w, int k, int s, S* out, ThreadPool* pool = nullptr) {
  const Index ho = (h - k) / s + 1;
  const Index wo = (w - k) / s + 1;
  const S divisor = static_cast<S>(k * k);
  constexpr Index kChannelsPerTask = 64;
  parallel_for(pool, (c + kChannelsPerTask - 1) / kChannelsPerTask, [&](std::int64_t task, int) {
    const Index c1 = std::min(c, (task + 1) * kChannelsPerTask);
    for (Index ch = task * kChannelsPerTask; ch < c1; ++ch) {
      const S* src = in + ch * h * w;
      S* dst = out + ch * ho * wo;
      if (k == 2 && s == 2) {  // the pyramid case; same summation order as the general loop, so same results
        for (Index oy = 0; oy < ho; ++oy) {
          const S* r0 = src + 2 * oy * w;
          const S* r1 = r0 + w;
          S* d = dst + oy * wo;
          for (Index ox = 0; ox < wo; ++ox) d[ox] = (((r0[2 * ox] + r0[2 * ox + 1]) + r1[2 * ox]) + r1[2 * ox + 1]) / divisor;
        }
        continue;
      }
      for (Index oy = 0; oy < ho; ++oy) {
        for (Index ox = 0; ox < wo; ++ox) {
          S sum = S(0);
          for (int i = 0; i < k; ++i)
            for (int j = 0; j < k; ++j) sum += src[(oy * s + i) * w + ox * s + j];
          dst[oy * wo + ox] = sum / divisor;
        }
      }
    }
  });
}
}  // namespace detail

/// out = avg_pool2d(in, kernel_size = k, stride = s) (floor mode, no padding); `out` is resized when needed.
template <class S>
inline void avg_pool2d(ConstTensorView3<S> in, int k, int s, Tensor3<S>& out, ThreadPool* pool = nullptr) {
  if (k < 1 || s < 1) throw Error("avg_pool2d: kernel and stride must be ≥ 1");
  if (in.dimension(1) < k || in.dimension(2) < k)
    throw Error("avg_pool2d: input " + shape_string(in) + " is smaller than the " + std::to_string(k) + "×" +
                std::to_string(k) + " window");
  ensure_shape(out, in.dimension(0), (in.dimension(1) - k) / s + 1, (in.dimension(2) - k) / s + 1);
  detail::avg_pool2d_raw(in.data(), in.dimension(0), in.dimension(1), in.dimension(2), k, s, out.data(), pool);
}

FLOWSLAM_END_NAMESPACE

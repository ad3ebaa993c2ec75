// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn/layers: bilinear resizing (F.interpolate, mode="bilinear") and RAFT's convex upsampling.
#pragma once

#include <algorithm>
#include <cmath>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {
/// Source coordinate of output index `dst` along one axis, PyTorch's `area_pixel_compute_source_index`
/// (aten/src/ATen/native/UpSample.h): align_corners maps the corner pixel centres onto each other,
/// src = dst·(in − 1)/(out − 1); otherwise pixel areas are aligned, src = (dst + ½)·in/out − ½, clamped at 0.
inline double bilinear_source_index(Index dst, Index in, Index out, bool align_corners) {
  if (align_corners) return out > 1 ? static_cast<double>(dst) * static_cast<double>(in - 1) / static_cast<double>(out - 1) : 0.0;
  const double src = (static_cast<double>(dst) + 0.5) * static_cast<double>(in) / static_cast<double>(out) - 0.5;
  return std::max(src, 0.0);
}
struct LerpTap {
  Index i0, i1;
  double w1;  // weight of i1; i0 gets 1 − w1
};
inline LerpTap lerp_tap(Index dst, Index in, Index out, bool align_corners) {
  const double src = bilinear_source_index(dst, in, out, align_corners);
  const Index i0 = std::min(static_cast<Index>(src), in - 1);
  const Index i1 = i0 + (i0 < in - 1 ? 1 : 0);
  return {i0, i1, src - static_cast<double>(i0)};
}
}  // namespace detail

/// out (C, out_h, out_w) = value_scale · bilinear resize of in (C, H, W), with PyTorch's `F.interpolate(...,
/// mode="bilinear", align_corners=...)` sampling positions (see detail::bilinear_source_index). RAFT's `upflow8`
/// is `resize_bilinear(flow, 8H, 8W, true, out, 8)`: the flow vectors are scaled with the grid.
template <class S>
inline void resize_bilinear(ConstTensorView3<S> in, Index out_h, Index out_w, bool align_corners, Tensor3<S>& out,
                            S value_scale = S(1), ThreadPool* pool = nullptr) {
  const Index c = in.dimension(0);
  const Index h = in.dimension(1);
  const Index w = in.dimension(2);
  if (h < 1 || w < 1 || out_h < 1 || out_w < 1) throw Error("resize_bilinear: empty input or output size");
  ensure_shape(out, c, out_h, out_w);
  parallel_for(pool, c, [&](std::int64_t ch, int) {
    const S* src = in.data() + ch * h * w;
    S* dst = out.data() + ch * out_h * out_w;
    for (Index oy = 0; oy < out_h; ++oy) {
      const detail::LerpTap ty = detail::lerp_tap(oy, h, out_h, align_corners);
      const S wy1 = static_cast<S>(ty.w1);
      const S wy0 = S(1) - wy1;
      const S* r0 = src + ty.i0 * w;
      const S* r1 = src + ty.i1 * w;
      for (Index ox = 0; ox < out_w; ++ox) {
        const detail::LerpTap tx = detail::lerp_tap(ox, w, out_w, align_corners);
        const S wx1 = static_cast<S>(tx.w1);
        const S wx0 = S(1) - wx1;
        dst[oy * out_w + ox] =
            value_scale * (wy0 * (wx0 * r0[tx.i0] + wx1 * r0[tx.i1]) + wy1 * (wx0 * r1[tx.i0] + wx1 * r1[tx.i1]));
      }
    }
  });
}

/// RAFT's convex upsampling (`RAFT.upsample_flow`, Teed & Deng, ECCV 2020, §3.3): each full-resolution pixel is a
/// convex combination of the 3×3 coarse neighbours of its cell, out[c, f·y + i, f·x + j] =
/// Σ_k softmax_k(mask[k·f² + i·f + j, y, x]) · value_scale · in[c, y + ky − 1, x + kx − 1] with k = 3·ky + kx
/// (zero outside the grid, as `F.unfold(padding=1)`). `mask` is (9·f², H, W); RAFT uses f = 8, value_scale = 8.
template <class S>
inline void convex_upsample(ConstTensorView3<S> in, ConstTensorView3<S> mask, int factor, Tensor3<S>& out,
                            S value_scale, ThreadPool* pool = nullptr) {
  const Index c = in.dimension(0);
  const Index h = in.dimension(1);
  const Index w = in.dimension(2);
  const Index f = factor;
  if (mask.dimension(0) != 9 * f * f || mask.dimension(1) != h || mask.dimension(2) != w)
    throw Error("convex_upsample: mask " + shape_string(mask) + " does not match input " + shape_string(in) +
                " with factor " + std::to_string(factor) + " (needs 9·f² channels)");
  ensure_shape(out, c, h * f, w * f);
  const Index hw = h * w;
  parallel_for(pool, h, [&](std::int64_t y, int) {
    S weights[9];
    for (Index x = 0; x < w; ++x) {
      for (Index i = 0; i < f; ++i) {
        for (Index j = 0; j < f; ++j) {
          const S* m = mask.data() + (i * f + j) * hw + y * w + x;
          S mx = m[0];
          for (int k = 1; k < 9; ++k) mx = std::max(mx, m[k * f * f * hw]);
          S sum = S(0);
          for (int k = 0; k < 9; ++k) {
            weights[k] = std::exp(m[k * f * f * hw] - mx);
            sum += weights[k];
          }
          for (Index ch = 0; ch < c; ++ch) {
            const S* src = in.data() + ch * hw;
            S acc = S(0);
            for (int k = 0; k < 9; ++k) {
              const Index yy = y + k / 3 - 1;
              const Index xx = x + k % 3 - 1;
              if (yy >= 0 && yy < h && xx >= 0 && xx < w) acc += weights[k] * src[yy * w + xx];
            }
            out.data()[ch * hw * f * f + (y * f + i) * (w * f) + x * f + j] = value_scale * acc / sum;
          }
        }
      }
    }
  });
}

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn/layers: 2-D convolution (PyTorch Conv2d semantics) as tiled im2col + GEMM, and a direct depthwise path.
#pragma once

#include <algorithm>
#include <array>
#include <cstring>
#include <string>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/detail/gemm.hpp"
#include "flowslam/nn/layers/activations.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Hyper-parameters of a convolution, as torch.nn.Conv2d's (square stride, padding and dilation; zero padding).
struct Conv2dOptions {
  int stride = 1;
  int padding = 0;   ///< zero rows/columns added on every side
  int dilation = 1;
  int groups = 1;    ///< in and out channels split into `groups` independent convolutions; groups = C is depthwise
  Activation activation = Activation::kNone;  ///< fused, applied to the output after the bias
};

namespace detail {

/// Output size along one axis: ⌊(in + 2p − d(k − 1) − 1) / s⌋ + 1 (torch.nn.Conv2d documentation).
[[nodiscard]] inline Index conv_output_size(Index in, Index k, int stride, int padding, int dilation) {
  return (in + 2 * padding - dilation * (k - 1) - 1) / stride + 1;
}

/// Tiling of the im2col path: a tile is a run of whole output rows whose column matrix (K × cols) holds about
/// kIm2colTileElems values (so it stays in L2 while the GEMM streams it), but at least kMinTileCols columns (so
/// the GEMM's packing of the weights is amortised). Tiles depend only on the layer shape, never on the thread count.
inline constexpr Index kIm2colTileElems = Index{1} << 16;
inline constexpr Index kMinTileCols = 256;
/// Columns per task of a 1×1 stride-1 convolution (a plain GEMM on the input, no copy).
inline constexpr Index kPointwiseTileCols = 2048;

/// The valid output-column range [lo, hi) for a kernel column whose input column is ox·s + dx.
inline void valid_columns(Index W, Index Wo, int s, Index dx, Index& lo, Index& hi) {
  lo = dx >= 0 ? 0 : (-dx + s - 1) / s;
  hi = (W - 1 - dx) < 0 ? 0 : (W - 1 - dx) / s + 1;
  hi = std::min(hi, Wo);
  lo = std::min(lo, hi);
}

/// im2col for output rows [oy0, oy1) of one group: `col` is K × ((oy1 − oy0)·Wo) row-major with K = Cg·kh·kw in
/// PyTorch's weight order (c, i, j), so the weight matrix multiplies it without any reordering.
template <class S>
inline void im2col_rows(const S* in, Index Cg, Index H, Index W, Index kh, Index kw, int s, int p, int d, Index Wo,
                        Index oy0, Index oy1, S* col) {
  const Index ncols = (oy1 - oy0) * Wo;
  for (Index c = 0; c < Cg; ++c) {
    const S* plane = in + c * H * W;
    for (Index i = 0; i < kh; ++i) {
      for (Index j = 0; j < kw; ++j) {
        S* dst = col + ((c * kh + i) * kw + j) * ncols;
        const Index dx = j * d - p;
        Index lo = 0;
        Index hi = 0;
        valid_columns(W, Wo, s, dx, lo, hi);
        for (Index oy = oy0; oy < oy1; ++oy) {
          S* row = dst + (oy - oy0) * Wo;
          const Index iy = oy * s + i * d - p;
          if (iy < 0 || iy >= H) {
            std::fill(row, row + Wo, S(0));
            continue;
          }
          const S* src = plane + iy * W;  // input column of output column ox: ox·s + dx (valid in [lo, hi))
          std::fill(row, row + lo, S(0));
          if (hi <= lo) {
            // no valid column
          } else if (s == 1) {
            std::copy(src + (lo + dx), src + (hi + dx), row + lo);
          } else {
            for (Index ox = lo; ox < hi; ++ox) row[ox] = src[ox * s + dx];
          }
          std::fill(row + hi, row + Wo, S(0));
        }
      }
    }
  }
}

/// Depthwise (one input channel per group) convolution by direct accumulation: out[o] = b[o] + Σ_ij w[o,i,j] ·
/// shifted input, the taps summed in (i, j) order. One task per output channel.
///
/// Each task first copies its input plane, zero-padded, into the slot's scratch, so no tap needs a bounds check.
/// Stride 1 then accumulates blocks of 4 output rows × 16 columns in registers over all the taps (4 independent FMA
/// chains); other strides accumulate row by row. Bounds-checked loops over 40-wide rows, the earlier form, ran the
/// FlowGRU-S update's 80-channel 3×3 depthwise convolution at 5 GMAC/s (158 µs; now 88 µs).
template <class S>
inline void depthwise_conv(const S* in, Index H, Index W, const S* weight, const S* bias, Index O, Index Og, Index kh,
                           Index kw, const Conv2dOptions& o, S* out, Index Ho, Index Wo, Workspace<S>& ws) {
  const Index s = o.stride;
  const Index d = o.dilation;
  const Index p = o.padding;
  // Stride 1 computes blocks of kRows output rows × kChunk columns, one register per row: kRows independent
  // multiply-add chains (a single chain waits on the FMA latency at every tap). The padded plane is large enough
  // for whole blocks; what falls outside the output is dropped.
  constexpr Index kChunk = 16;
  constexpr Index kRows = 4;
  const bool unit = s == 1;
  const Index ho_blocks = unit ? (Ho + kRows - 1) / kRows * kRows : Ho;
  const Index wo_chunks = unit ? (Wo + kChunk - 1) / kChunk * kChunk : Wo;
  const Index Hp = std::max(H + 2 * p, (ho_blocks - 1) * s + (kh - 1) * d + 1);
  const Index Wp = std::max(W + 2 * p, (wo_chunks - 1) * s + (kw - 1) * d + 1);
  parallel_for(ws.pool(), O, [&](std::int64_t oc, int slot) {
    S* __restrict padded = ws.scratch(slot, static_cast<std::size_t>(Hp * Wp));
    const S* plane = in + (oc / Og) * H * W;
    using Row = Eigen::Array<S, Eigen::Dynamic, 1>;  // Eigen's inline vector copies: a memmove call per short
    Eigen::Map<Row>(padded, Hp * Wp).setZero();      // row cost more than the copy itself
    for (Index y = 0; y < H; ++y) Eigen::Map<Row>(padded + (y + p) * Wp + p, W) = Eigen::Map<const Row>(plane + y * W, W);
    S* __restrict dst = out + oc * Ho * Wo;
    const S* w = weight + oc * kh * kw;
    const S b = bias != nullptr ? bias[oc] : S(0);
    if (unit) {
      using Chunk = Eigen::Array<S, kChunk, 1>;
      for (Index oy0 = 0; oy0 < Ho; oy0 += kRows) {
        for (Index ox0 = 0; ox0 < Wo; ox0 += kChunk) {
          std::array<Chunk, kRows> acc;
          for (Chunk& a : acc) a.setConstant(b);
          for (Index i = 0; i < kh; ++i)
            for (Index j = 0; j < kw; ++j) {
              const S wv = w[i * kw + j];
              const S* src = padded + (oy0 + i * d) * Wp + j * d + ox0;
              for (Index r = 0; r < kRows; ++r) acc[static_cast<std::size_t>(r)] += wv * Eigen::Map<const Chunk>(src + r * Wp);
            }
          const Index n = std::min(kChunk, Wo - ox0);
          for (Index r = 0; r < std::min(kRows, Ho - oy0); ++r)
            Eigen::Map<Row>(dst + (oy0 + r) * Wo + ox0, n) = acc[static_cast<std::size_t>(r)].head(n);
        }
      }
    } else {
      for (Index oy = 0; oy < Ho; ++oy) {
        S* __restrict row = dst + oy * Wo;
        std::fill(row, row + Wo, b);
        for (Index i = 0; i < kh; ++i)
          for (Index j = 0; j < kw; ++j) {
            const S wv = w[i * kw + j];
            const S* __restrict src = padded + (oy * s + i * d) * Wp + j * d;
            for (Index ox = 0; ox < Wo; ++ox) row[ox] += wv * src[ox * s];
          }
      }
    }
    apply_activation(o.activation, dst, Ho * Wo);
  });
}

/// A stride-1 convolution with few outputs (O·kh·kw ≤ kShiftGemmMaxRows, e.g. FlowGRU's 3×3 flow head with 4): im2col
/// would copy the input kh·kw times for a GEMM only O rows tall. Instead one GEMM computes every tap's output plane,
/// U[(i, j, o)] = Σ_c w[o, c, i, j] · in[c] (kh·kw·O rows, the input read in place), and each output sums its
/// kh·kw planes shifted by the tap's offset: out[o](y, x) = b[o] + Σ_ij U[(i, j, o)](y + i·d − p, x + j·d − p).
inline constexpr Index kShiftGemmMaxRows = 64;
template <class S>
inline void shift_gemm_conv(const S* in, Index C, Index H, Index W, const S* weight, const S* bias, Index O, Index kh,
                            Index kw, const Conv2dOptions& o, S* out, Index Ho, Index Wo, Workspace<S>& ws) {
  const Index taps = kh * kw;
  const Index R = taps * O;
  const Index N = H * W;
  typename Workspace<S>::Frame frame(ws);
  S* wt = frame.alloc(static_cast<std::size_t>(R * C));  // wt[(t·O + o), c] = w[o, c, t]
  S* u = frame.alloc(static_cast<std::size_t>(R * N));
  for (Index oc = 0; oc < O; ++oc)
    for (Index c = 0; c < C; ++c)
      for (Index t = 0; t < taps; ++t) wt[(t * O + oc) * C + c] = weight[(oc * C + c) * taps + t];
  const Index n_tiles = (N + kPointwiseTileCols - 1) / kPointwiseTileCols;
  parallel_for(ws.pool(), n_tiles, [&](std::int64_t t, int slot) {
    const Index c0 = t * kPointwiseTileCols;
    const Index nc = std::min(kPointwiseTileCols, N - c0);
    for (Index r = 0; r < R; ++r) std::fill(u + r * N + c0, u + r * N + c0 + nc, S(0));
    gemm_accumulate<Eigen::RowMajor, Eigen::RowMajor>(R, nc, C, wt, C, in + c0, N, u + c0, N, S(1), ws, slot);
  });
  parallel_for(ws.pool(), O, [&](std::int64_t oc, int) {
    S* __restrict dst = out + oc * Ho * Wo;
    std::fill(dst, dst + Ho * Wo, bias != nullptr ? bias[oc] : S(0));
    for (Index i = 0; i < kh; ++i)
      for (Index j = 0; j < kw; ++j) {
        const S* __restrict plane = u + ((i * kw + j) * O + oc) * N;
        const Index dy = i * o.dilation - o.padding;
        const Index dx = j * o.dilation - o.padding;
        Index lo = 0;
        Index hi = 0;
        valid_columns(W, Wo, 1, dx, lo, hi);
        for (Index oy = std::max<Index>(0, -dy); oy < std::min(Ho, H - dy); ++oy) {
          S* __restrict row = dst + oy * Wo;
          const S* __restrict src = plane + (oy + dy) * W + dx;
          for (Index ox = lo; ox < hi; ++ox) row[ox] += src[ox];
        }
      }
    apply_activation(o.activation, dst, Ho * Wo);
  });
}

/// The convolution on raw row-major buffers: in (C, H, W), weight (O, C/groups, kh, kw), bias (O) or null,
/// out (O, Ho, Wo). Shapes must be consistent (checked by the callers).
template <class S>
inline void conv2d_raw(const S* in, Index C, Index H, Index W, const S* weight, const S* bias, Index O, Index kh,
                       Index kw, const Conv2dOptions& o, S* out, Workspace<S>& ws) {
  const Index Ho = conv_output_size(H, kh, o.stride, o.padding, o.dilation);
  const Index Wo = conv_output_size(W, kw, o.stride, o.padding, o.dilation);
  const Index G = o.groups;
  const Index Cg = C / G;
  const Index Og = O / G;
  const Index K = Cg * kh * kw;
  const Index N = Ho * Wo;
  if (Cg == 1 && kh * kw > 1) {
    depthwise_conv(in, H, W, weight, bias, O, Og, kh, kw, o, out, Ho, Wo, ws);
    return;
  }
  if (G == 1 && kh * kw > 1 && o.stride == 1 && O * kh * kw <= kShiftGemmMaxRows) {
    shift_gemm_conv(in, C, H, W, weight, bias, O, kh, kw, o, out, Ho, Wo, ws);
    return;
  }
  const bool pointwise = kh == 1 && kw == 1 && o.stride == 1 && o.padding == 0;
  Index rows_per_tile = 1;
  if (pointwise) {
    rows_per_tile = std::max<Index>(1, (kPointwiseTileCols + Wo - 1) / Wo);
  } else {
    const Index by_budget = kIm2colTileElems / std::max<Index>(1, K * Wo);
    const Index by_width = (kMinTileCols + Wo - 1) / Wo;
    rows_per_tile = std::max<Index>({Index{1}, by_budget, by_width});
  }
  rows_per_tile = std::min(rows_per_tile, Ho);
  const Index n_tiles = (Ho + rows_per_tile - 1) / rows_per_tile;

  parallel_for(ws.pool(), G * n_tiles, [&](std::int64_t task, int slot) {
    const Index g = task / n_tiles;
    const Index oy0 = (task % n_tiles) * rows_per_tile;
    const Index oy1 = std::min(Ho, oy0 + rows_per_tile);
    const Index c0 = oy0 * Wo;
    const Index nc = (oy1 - oy0) * Wo;
    S* out_g = out + g * Og * N;
    for (Index oc = 0; oc < Og; ++oc)
      std::fill(out_g + oc * N + c0, out_g + oc * N + c0 + nc, bias != nullptr ? bias[g * Og + oc] : S(0));
    const S* in_g = in + g * Cg * H * W;
    const S* b = nullptr;
    Index ldb = 0;
    if (pointwise) {
      b = in_g + c0;
      ldb = N;
    } else {
      S* col = ws.scratch(slot, static_cast<std::size_t>(K * nc));
      im2col_rows(in_g, Cg, H, W, kh, kw, o.stride, o.padding, o.dilation, Wo, oy0, oy1, col);
      b = col;
      ldb = nc;
    }
    gemm_accumulate<Eigen::RowMajor, Eigen::RowMajor>(Og, nc, K, weight + g * Og * K, K, b, ldb, out_g + c0, N, S(1),
                                                      ws, slot);
    if (o.activation != Activation::kNone)
      for (Index oc = 0; oc < Og; ++oc) apply_activation(o.activation, out_g + oc * N + c0, nc);
  });
}

}  // namespace detail

/// A 2-D convolution layer with PyTorch's `Conv2d` semantics (cross-correlation, zero padding, groups, bias) and
/// weights in its layout (O, I/groups, kH, kW).
///
/// Implementation: im2col over tiles of whole output rows (each tile's column matrix sized to stay in cache),
/// then one GEMM per tile through Eigen's GEBP kernel with packing buffers from the workspace (detail/gemm.hpp);
/// 1×1 stride-1 convolutions multiply the input directly, depthwise convolutions (one input channel per group)
/// accumulate taps directly. Tiles are the parallel tasks (bit-identical results for any pool size).
template <class S>
class Conv2d {
 public:
  Conv2d() = default;

  /// `weight` (O, I/groups, kh, kw); `bias` (O) or empty for none.
  Conv2d(Tensor4<S> weight, Tensor1<S> bias, Conv2dOptions options)
      : weight_(std::move(weight)), bias_(std::move(bias)), options_(options) {
    validate();
  }

  /// Loads `<prefix>.weight` (which must have `shape` (O, I/groups, kh, kw)) and, if `with_bias`, `<prefix>.bias`
  /// (O) from a safetensors file.
  [[nodiscard]] static Conv2d load(const SafeTensors& file, const std::string& prefix, const std::array<Index, 4>& shape,
                                   Conv2dOptions options, bool with_bias = true) {
    Tensor4<S> w = file.tensor<S, 4>(prefix + ".weight", shape);
    Tensor1<S> b;
    if (with_bias) b = file.tensor<S, 1>(prefix + ".bias", std::array<Index, 1>{shape[0]});
    return Conv2d(std::move(w), std::move(b), options);
  }

  [[nodiscard]] Index out_channels() const noexcept { return weight_.dimension(0); }
  [[nodiscard]] Index in_channels() const noexcept { return weight_.dimension(1) * options_.groups; }
  [[nodiscard]] Index kernel_h() const noexcept { return weight_.dimension(2); }
  [[nodiscard]] Index kernel_w() const noexcept { return weight_.dimension(3); }
  [[nodiscard]] const Conv2dOptions& options() const noexcept { return options_; }
  [[nodiscard]] const Tensor4<S>& weight() const noexcept { return weight_; }
  [[nodiscard]] const Tensor1<S>& bias() const noexcept { return bias_; }
  [[nodiscard]] bool has_bias() const noexcept { return bias_.size() > 0; }

  /// Output height and width for an H × W input.
  [[nodiscard]] std::array<Index, 2> output_size(Index h, Index w) const {
    return {detail::conv_output_size(h, kernel_h(), options_.stride, options_.padding, options_.dilation),
            detail::conv_output_size(w, kernel_w(), options_.stride, options_.padding, options_.dilation)};
  }

  /// out = act(conv(in) + bias); `out` is resized to (O, Ho, Wo) when its shape differs.
  void forward(ConstTensorView3<S> in, Tensor3<S>& out, Workspace<S>& ws) const {
    check_input(in.dimension(0), in.dimension(1), in.dimension(2));
    const auto [ho, wo] = output_size(in.dimension(1), in.dimension(2));
    ensure_shape(out, out_channels(), ho, wo);
    forward_raw(in.data(), in.dimension(1), in.dimension(2), out.data(), ws);
  }

  /// The same on raw buffers: `in` holds (in_channels(), h, w), `out` room for (O, Ho, Wo); no checks beyond
  /// the input size.
  void forward_raw(const S* in, Index h, Index w, S* out, Workspace<S>& ws) const {
    check_input(in_channels(), h, w);
    detail::conv2d_raw(in, in_channels(), h, w, weight_.data(), has_bias() ? bias_.data() : nullptr, out_channels(),
                       kernel_h(), kernel_w(), options_, out, ws);
  }

  /// out (O, n) = act(W · in + bias) for a 1×1 convolution (stride 1, no padding, groups 1) whose input is stored
  /// pixel-major: `in` is (n × in_channels()) row-major, each pixel's channels contiguous (CorrPyramid::lookup_rows).
  /// One GEMM with a column-major right-hand side per tile of pixels; no transpose.
  void forward_pixel_major(const S* in, Index n, S* out, Workspace<S>& ws) const {
    pointwise_gemm<Eigen::ColMajor>(in, n, out, false, ws);
  }

  /// out = act(out + W · in + bias) for a 1×1 convolution (stride 1, no padding, groups 1) on (in_channels(), n):
  /// `out` (O, n) already holds a partial sum — e.g. what input channels that stay constant over a loop contribute,
  /// computed once.
  void forward_accumulate_raw(const S* in, Index n, S* out, Workspace<S>& ws) const {
    pointwise_gemm<Eigen::RowMajor>(in, n, out, true, ws);
  }

  /// Multiply–adds × 2 for an H × W input (the usual FLOP count).
  [[nodiscard]] double flops(Index h, Index w) const {
    const auto [ho, wo] = output_size(h, w);
    return 2.0 * static_cast<double>(out_channels()) * static_cast<double>(weight_.dimension(1) * kernel_h() * kernel_w()) *
           static_cast<double>(ho * wo);
  }

 private:
  /// The two pointwise forms above: `in` is (K, n) for a row-major right-hand side, (n, K) for a column-major one.
  template <int RhsOrder>
  void pointwise_gemm(const S* in, Index n, S* out, bool accumulate, Workspace<S>& ws) const {
    const auto& o = options_;
    if (kernel_h() != 1 || kernel_w() != 1 || o.stride != 1 || o.padding != 0 || o.groups != 1)
      throw Error("Conv2d: the pixel-major and accumulating forms take only 1×1 stride-1 convolutions without padding "
                  "or groups");
    const Index O = out_channels();
    const Index K = in_channels();
    const Index n_tiles = (n + detail::kPointwiseTileCols - 1) / detail::kPointwiseTileCols;
    parallel_for(ws.pool(), n_tiles, [&](std::int64_t t, int slot) {
      const Index c0 = t * detail::kPointwiseTileCols;
      const Index nc = std::min(detail::kPointwiseTileCols, n - c0);
      for (Index oc = 0; oc < O; ++oc) {
        S* row = out + oc * n + c0;
        const S b = has_bias() ? bias_(oc) : S(0);
        if (!accumulate) {
          std::fill(row, row + nc, b);
        } else if (has_bias()) {
          for (Index i = 0; i < nc; ++i) row[i] += b;
        }
      }
      const S* rhs = RhsOrder == Eigen::RowMajor ? in + c0 : in + c0 * K;
      const Index ldb = RhsOrder == Eigen::RowMajor ? n : K;
      detail::gemm_accumulate<Eigen::RowMajor, RhsOrder>(O, nc, K, weight_.data(), K, rhs, ldb, out + c0, n, S(1), ws,
                                                         slot);
      if (o.activation != Activation::kNone)
        for (Index oc = 0; oc < O; ++oc) apply_activation(o.activation, out + oc * n + c0, nc);
    });
  }

  void validate() const {
    const auto& o = options_;
    if (o.stride < 1 || o.dilation < 1 || o.padding < 0 || o.groups < 1)
      throw Error("Conv2d: stride, dilation and groups must be ≥ 1 and padding ≥ 0");
    if (weight_.size() == 0) throw Error("Conv2d: empty weight " + shape_string(weight_));
    if (out_channels() % o.groups != 0)
      throw Error("Conv2d: " + std::to_string(out_channels()) + " output channels are not divisible by groups = " +
                  std::to_string(o.groups));
    if (bias_.size() != 0 && bias_.dimension(0) != out_channels())
      throw Error("Conv2d: bias has " + std::to_string(bias_.dimension(0)) + " values for " +
                  std::to_string(out_channels()) + " output channels");
  }
  void check_input(Index c, Index h, Index w) const {
    if (c != in_channels())
      throw Error("Conv2d: input has " + std::to_string(c) + " channels, the layer expects " +
                  std::to_string(in_channels()));
    const auto [ho, wo] = output_size(h, w);
    if (ho < 1 || wo < 1)
      throw Error("Conv2d: input " + std::to_string(h) + "×" + std::to_string(w) + " is smaller than the kernel");
  }

  Tensor4<S> weight_;
  Tensor1<S> bias_;
  Conv2dOptions options_;
};

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn: RAFT's all-pairs correlation volume, its average-pooled pyramid and the radius lookup.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/detail/gemm.hpp"
#include "flowslam/nn/layers/pooling.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Where `CorrPyramid::lookup` places the query on a pooled level ℓ.
enum class CorrLookupAlignment {
  /// RAFT/DROID: q = coords / 2^ℓ (pooled pixel j treated as sitting at 2^ℓ·j; needed for their weights).
  kRaft,
  /// Pixel-centre mapping: q = (coords + ½) / 2^ℓ − ½, the true position on the pooled grid (flowslam's FlowGRU,
  /// tools/training/flowgru.py `corr_lookup`).
  kPixelCentre,
};

/// The all-pairs correlation pyramid of RAFT (Teed & Deng, ECCV 2020, §3.2, `core/corr.py` `CorrBlock`) and
/// DROID-SLAM (`modules/corr.py`).
///
/// **Volume.** For features f1 (D, H1, W1) and f2 (D, H2, W2), level 0 is
///   C⁰[p, y, x] = scale · Σ_d f1[d, p] · f2[d, y, x],
/// one row of H2 × W2 target values per source pixel p = y1·W1 + x1 (stored as an (H1·W1, H2, W2) tensor; one GEMM).
/// RAFT uses scale = 1/√D, DROID 1/16 (it correlates f/4 with f/4).
///
/// **Pyramid.** Level ℓ = avg_pool2d(level ℓ−1, 2, stride 2) over the *target* dimensions only (floor sizes).
///
/// **Lookup and coordinate convention.** `coords` is (2, H1, W1): channel 0 is x (column), channel 1 is y (row) of
/// each source pixel's current match in level-0 target pixels, with integer values at pixel centres (x = 0 is the
/// centre of column 0; RAFT's `coords_grid`, i.e. `grid_sample` with align_corners = True). At level ℓ the query is
/// coords / 2^ℓ — exactly RAFT's `centroid_lvl = coords / 2**i`, which treats pooled pixel j as sitting at 2^ℓ·j,
/// not at its true centre 2^ℓ·j + (2^ℓ − 1)/2 (a quirk kept for weight compatibility); `lookup(...,
/// CorrLookupAlignment::kPixelCentre)` queries (coords + ½)/2^ℓ − ½ instead (flowslam's FlowGRU). Around the query, the
/// (2r+1)² offsets (dx, dy) ∈ [−r, r]² are sampled bilinearly, samples outside the target grid counting 0.
/// Output channel ℓ·(2r+1)² + (dx + r)·(2r+1) + (dy + r): x-offset-major, as RAFT's `meshgrid(dy, dx)` stacking
/// and DROID's `corr_index_forward` kernel both produce.
template <class S>
class CorrPyramid {
 public:
  /// DROID-SLAM's scale, (f1/4)·(f2/4).
  static constexpr double kDroidScale = 1.0 / 16.0;
  /// RAFT's scale for D-dimensional features.
  [[nodiscard]] static double raft_scale(Index d) { return 1.0 / std::sqrt(static_cast<double>(d)); }

  /// Builds (or rebuilds, reusing its memory when the sizes repeat) the pyramid of `num_levels` ≥ 1 levels.
  void build(ConstTensorView3<S> f1, ConstTensorView3<S> f2, int num_levels, double scale, Workspace<S>& ws) {
    if (f1.dimension(0) != f2.dimension(0))
      throw Error("CorrPyramid: feature dimensions differ, " + shape_string(f1) + " vs " + shape_string(f2));
    if (num_levels < 1) throw Error("CorrPyramid: num_levels must be ≥ 1");
    const Index d = f1.dimension(0);
    h1_ = f1.dimension(1);
    w1_ = f1.dimension(2);
    const Index n1 = h1_ * w1_;
    Index h = f2.dimension(1);
    Index w = f2.dimension(2);
    for (int l = 1; l < num_levels; ++l) {
      if (h / 2 < 1 || w / 2 < 1)
        throw Error("CorrPyramid: a " + std::to_string(f2.dimension(1)) + "×" + std::to_string(f2.dimension(2)) +
                    " target grid cannot be pooled " + std::to_string(num_levels - 1) + " times");
      h /= 2;
      w /= 2;
    }
    levels_.resize(static_cast<std::size_t>(num_levels));
    ensure_shape(levels_[0], n1, f2.dimension(1), f2.dimension(2));
    const Index n2 = f2.dimension(1) * f2.dimension(2);
    S* c0 = levels_[0].data();
    // C (n1 × n2) = scale · f1ᵀ f2; f1 (d × n1 row-major) is f1ᵀ column-major. Tasks: blocks of source pixels.
    constexpr Index kRowsPerTask = 128;
    parallel_for(ws.pool(), (n1 + kRowsPerTask - 1) / kRowsPerTask, [&](std::int64_t t, int slot) {
      const Index r0 = t * kRowsPerTask;
      const Index rows = std::min(kRowsPerTask, n1 - r0);
      std::fill(c0 + r0 * n2, c0 + (r0 + rows) * n2, S(0));
      detail::gemm_accumulate<Eigen::ColMajor, Eigen::RowMajor>(rows, n2, d, f1.data() + r0, n1, f2.data(), n2,
                                                                c0 + r0 * n2, n2, static_cast<S>(scale), ws, slot);
    });
    for (int l = 1; l < num_levels; ++l) {
      const Tensor3<S>& prev = levels_[static_cast<std::size_t>(l - 1)];
      avg_pool2d(cview(prev), 2, 2, levels_[static_cast<std::size_t>(l)], ws.pool());
    }
  }

  [[nodiscard]] int num_levels() const noexcept { return static_cast<int>(levels_.size()); }
  /// Level ℓ as (H1·W1, H2/2^ℓ, W2/2^ℓ).
  [[nodiscard]] const Tensor3<S>& level(int l) const { return levels_.at(static_cast<std::size_t>(l)); }
  [[nodiscard]] Index source_height() const noexcept { return h1_; }
  [[nodiscard]] Index source_width() const noexcept { return w1_; }
  /// Channels of a lookup with radius r.
  [[nodiscard]] Index lookup_channels(int radius) const noexcept {
    return static_cast<Index>(num_levels()) * (2 * radius + 1) * (2 * radius + 1);
  }

  /// out (L·(2r+1)², H1, W1) = the bilinear window samples around `coords` (2, H1, W1) (see the class comment);
  /// `alignment` selects the query position on the pooled levels (level 0 is the same for both).
  void lookup(ConstTensorView3<S> coords, int radius, Tensor3<S>& out, ThreadPool* pool = nullptr,
              CorrLookupAlignment alignment = CorrLookupAlignment::kRaft) const {
    check_lookup(coords, radius);
    const Index n1 = h1_ * w1_;
    const Index side = 2 * radius + 1;
    ensure_shape(out, lookup_channels(radius), h1_, w1_);
    for_each_window(coords, alignment, pool, [&](Index p, int l, const S* c, Index h, Index w, S x, S y) {
      sample_window(c, h, w, x, y, radius, out.data() + (static_cast<Index>(l) * side * side) * n1 + p, side * n1, n1);
    });
  }

  /// The same samples as `lookup`, one row per source pixel: out (H1·W1, L·(2r+1)²), pixel p's sample of level ℓ
  /// at offset (dx, dy) in column ℓ·(2r+1)² + (dy + r)·(2r+1) + (dx + r) — dy-major, the transpose of `lookup`'s
  /// channel order. Each window is one contiguous run, computed row by row in registers for radius ≤ 4: the layout
  /// FlowGRUNet's 1×1 motion-encoder convolution reads (its weights permuted to match). Scattering every sample to
  /// its own channel plane, `lookup`'s layout, made the lookup FlowGRU-S's slowest step.
  void lookup_rows(ConstTensorView3<S> coords, int radius, Tensor2<S>& out, ThreadPool* pool = nullptr,
                   CorrLookupAlignment alignment = CorrLookupAlignment::kRaft) const {
    check_lookup(coords, radius);
    const Index n1 = h1_ * w1_;
    const Index side = 2 * radius + 1;
    const Index channels = lookup_channels(radius);
    if (out.dimension(0) != n1 || out.dimension(1) != channels) out.resize(n1, channels);
    const auto run = [&]<int R>() {
      for_each_window(coords, alignment, pool, [&](Index p, int l, const S* c, Index h, Index w, S x, S y) {
        S* dst = out.data() + p * channels + static_cast<Index>(l) * side * side;
        if constexpr (R > 0) {
          sample_window_rows<R>(c, h, w, x, y, dst);
        } else {
          sample_window(c, h, w, x, y, radius, dst, 1, side);
        }
      });
    };
    switch (radius) {
      case 1: run.template operator()<1>(); break;
      case 2: run.template operator()<2>(); break;
      case 3: run.template operator()<3>(); break;
      case 4: run.template operator()<4>(); break;
      default: run.template operator()<0>(); break;
    }
  }

 private:
  void check_lookup(ConstTensorView3<S> coords, int radius) const {
    if (levels_.empty()) throw Error("CorrPyramid::lookup before build");
    if (coords.dimension(0) != 2 || coords.dimension(1) != h1_ || coords.dimension(2) != w1_)
      throw Error("CorrPyramid::lookup: coords " + shape_string(coords) + " must be (2, " + std::to_string(h1_) + ", " +
                  std::to_string(w1_) + ")");
    if (radius < 0) throw Error("CorrPyramid::lookup: negative radius");
  }

  /// Calls f(p, ℓ, target map of p at level ℓ, its h, w, query x, y) for every source pixel and level; tasks are
  /// blocks of source pixels.
  template <class F>
  void for_each_window(ConstTensorView3<S> coords, CorrLookupAlignment alignment, ThreadPool* pool, F&& f) const {
    const Index n1 = h1_ * w1_;
    constexpr Index kPixelsPerTask = 256;
    parallel_for(pool, (n1 + kPixelsPerTask - 1) / kPixelsPerTask, [&](std::int64_t t, int) {
      const Index p1 = std::min(n1, (t + 1) * kPixelsPerTask);
      for (Index p = t * kPixelsPerTask; p < p1; ++p) {
        for (int l = 0; l < num_levels(); ++l) {
          const Tensor3<S>& lv = levels_[static_cast<std::size_t>(l)];
          const S inv = S(1) / static_cast<S>(Index{1} << l);
          S qx = coords.data()[p] * inv;
          S qy = coords.data()[n1 + p] * inv;
          if (alignment == CorrLookupAlignment::kPixelCentre) {
            qx = (coords.data()[p] + S(0.5)) * inv - S(0.5);
            qy = (coords.data()[n1 + p] + S(0.5)) * inv - S(0.5);
          }
          f(p, l, lv.data() + p * lv.dimension(1) * lv.dimension(2), lv.dimension(1), lv.dimension(2), qx, qy);
        }
      }
    });
  }

  /// Whether the window around (x, y) misses the map entirely (or x, y is NaN); clamping out such queries first
  /// keeps floor() in range.
  static bool window_outside(Index h, Index w, S x, S y, int r) {
    const S lo = static_cast<S>(-(r + 2));
    return !(x > lo && x < static_cast<S>(w + r + 1) && y > lo && y < static_cast<S>(h + r + 1));
  }

  /// The (2r+1)² bilinear samples of one target map `c` (h × w) around (x, y); the sample at offset (dx, dy) goes to
  /// out[(dx + r)·stride_dx + (dy + r)·stride_dy]; taps outside the map count 0 (grid_sample's zero padding).
  ///
  /// Hand-written rather than a per-sample 4-tap gather (the profile's hot spot: 1/3 of a FlowGRU iteration): the
  /// (2r+2)² integer taps are read once into a patch, then interpolated separably — along x into (2r+2) × (2r+1)
  /// rows, then along y — 2 multiply-adds per output instead of 4 bounds-checked reads and 4 products. Equal to
  /// grid_sample's nw/ne/sw/se sum up to float rounding (test_nn: within 1e-5 of a double brute force).
  static void sample_window(const S* c, Index h, Index w, S x, S y, int r, S* out, Index stride_dx, Index stride_dy) {
    const Index side = 2 * r + 1;
    if (window_outside(h, w, x, y, r)) {
      for (Index i = 0; i < side; ++i)
        for (Index j = 0; j < side; ++j) out[i * stride_dx + j * stride_dy] = S(0);
      return;
    }
    const S fx0 = std::floor(x);
    const S fy0 = std::floor(y);
    const S ax = x - fx0;
    const S ay = y - fy0;
    const Index px0 = static_cast<Index>(fx0) - r;  // the patch's first column and row
    const Index py0 = static_cast<Index>(fy0) - r;
    const Index ps = side + 1;                      // patch side
    if (ps > kMaxPatchSide) {                       // radius > 7: no stack patch; the plain 4-tap gather
      const auto at = [&](Index yy, Index xx) { return (yy >= 0 && yy < h && xx >= 0 && xx < w) ? c[yy * w + xx] : S(0); };
      for (Index i = 0; i < side; ++i)
        for (Index j = 0; j < side; ++j)
          out[i * stride_dx + j * stride_dy] =
              (S(1) - ay) * ((S(1) - ax) * at(py0 + j, px0 + i) + ax * at(py0 + j, px0 + i + 1)) +
              ay * ((S(1) - ax) * at(py0 + j + 1, px0 + i) + ax * at(py0 + j + 1, px0 + i + 1));
      return;
    }
    S rows[kMaxPatchSide * kMaxPatchSide];  // rows[jj·side + i]: patch row jj interpolated along x at column i
    const bool inside = px0 >= 0 && py0 >= 0 && px0 + ps <= w && py0 + ps <= h;
    for (Index jj = 0; jj < ps; ++jj) {
      S patch_row[kMaxPatchSide];
      if (inside) {
        std::copy(c + (py0 + jj) * w + px0, c + (py0 + jj) * w + px0 + ps, patch_row);
      } else {
        read_patch_row(c, h, w, px0, py0 + jj, ps, patch_row);
      }
      for (Index i = 0; i < side; ++i) rows[jj * side + i] = (S(1) - ax) * patch_row[i] + ax * patch_row[i + 1];
    }
    for (Index i = 0; i < side; ++i)    // dx = i − r
      for (Index j = 0; j < side; ++j)  // dy = j − r
        out[i * stride_dx + j * stride_dy] = (S(1) - ay) * rows[j * side + i] + ay * rows[(j + 1) * side + i];
  }

  /// `sample_window` for a compile-time radius R, written dy-major and contiguous (out[(dy + R)·(2R+1) + dx + R]):
  /// every loop has a fixed trip count, so the compiler keeps the patch in registers and vectorises along x.
  template <int R>
  static void sample_window_rows(const S* c, Index h, Index w, S x, S y, S* out) {
    constexpr Index side = 2 * R + 1;
    constexpr Index ps = side + 1;
    if (window_outside(h, w, x, y, R)) {
      std::fill(out, out + side * side, S(0));
      return;
    }
    const S fx0 = std::floor(x);
    const S fy0 = std::floor(y);
    const S ax = x - fx0;
    const S ay = y - fy0;
    const Index px0 = static_cast<Index>(fx0) - R;
    const Index py0 = static_cast<Index>(fy0) - R;
    const bool inside = px0 >= 0 && py0 >= 0 && px0 + ps <= w && py0 + ps <= h;
    S prev[side]{};  // patch row jj − 1 interpolated along x
    for (Index jj = 0; jj < ps; ++jj) {
      S patch_row[ps];
      if (inside) {
        for (Index i = 0; i < ps; ++i) patch_row[i] = c[(py0 + jj) * w + px0 + i];
      } else {
        read_patch_row(c, h, w, px0, py0 + jj, ps, patch_row);
      }
      S cur[side];
      for (Index i = 0; i < side; ++i) cur[i] = (S(1) - ax) * patch_row[i] + ax * patch_row[i + 1];
      if (jj > 0)
        for (Index i = 0; i < side; ++i) out[(jj - 1) * side + i] = (S(1) - ay) * prev[i] + ay * cur[i];
      std::copy(cur, cur + side, prev);
    }
  }

  /// Row yy of the map, columns [x0, x0 + n), zero outside.
  static void read_patch_row(const S* c, Index h, Index w, Index x0, Index yy, Index n, S* dst) {
    if (yy < 0 || yy >= h) {
      std::fill(dst, dst + n, S(0));
      return;
    }
    for (Index i = 0; i < n; ++i) {
      const Index xx = x0 + i;
      dst[i] = (xx >= 0 && xx < w) ? c[yy * w + xx] : S(0);
    }
  }

  static constexpr Index kMaxPatchSide = 16;  ///< radius ≤ 7 uses the separable patch path

  std::vector<Tensor3<S>> levels_;
  Index h1_ = 0;
  Index w1_ = 0;
};

FLOWSLAM_END_NAMESPACE

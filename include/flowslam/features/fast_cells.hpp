// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: ORB-SLAM3's FAST detection in 35-px cells with the 20 → 7 threshold fallback
// (`ORBextractor::ComputeKeyPointsOctTree`, spec §2.2), and a faster exact equivalent of it.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "flowslam/version.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#include <immintrin.h>  // the AVX2 first pass, compiled by a target attribute (see fast_first_pass_row_avx2)
#endif
#endif

FLOWSLAM_BEGIN_NAMESPACE

/// The FAST cell layout of one pyramid level (ORB-SLAM3 `ComputeKeyPointsOctTree`, spec §2.2).
///
/// The detection area is [16, cols−16) × [16, rows−16) (16 = EDGE_THRESHOLD − 3), split into n_cols × n_rows
/// cells, n_cols = floor(width / 35), of ceil(width / n_cols) px; each cell *window* reaches 6 px into its
/// right and lower neighbours. FAST only reports corners 3 px inside its window, so the windows' interiors
/// — [19 + j·w, 19 + (j+1)·w) clipped to [19, cols−19), likewise in y — tile [19, cols−19) × [19, rows−19)
/// exactly: every pixel belongs to one cell.
struct FastCellGrid {
  static constexpr int kEdgeThreshold = 19;  ///< ORB-SLAM3 EDGE_THRESHOLD
  static constexpr int kCellSize = 35;       ///< ORB-SLAM3 W
  static constexpr int kOverlap = 6;         ///< a window's reach into its neighbour (FAST's ring, both sides)
  static constexpr int kRing = 3;            ///< FAST's circle radius: corners lie ≥ 3 px inside a window

  bool valid = false;
  int min_border = 0, max_x = 0, max_y = 0;  ///< area [min_border, max_x) × [min_border, max_y), level pixels
  int width = 0, height = 0, n_cols = 0, n_rows = 0, w_cell = 0, h_cell = 0;

  /// The layout for a level of `level` size. ORB-SLAM3 divides by zero on levels narrower than 35 px; here such
  /// levels get one cell, and levels without any interior are `valid == false`.
  [[nodiscard]] static FastCellGrid make(cv::Size level) {
    FastCellGrid g;
    g.min_border = kEdgeThreshold - kRing;
    g.max_x = level.width - kEdgeThreshold + kRing;
    g.max_y = level.height - kEdgeThreshold + kRing;
    g.width = g.max_x - g.min_border;
    g.height = g.max_y - g.min_border;
    g.valid = g.width > 2 * kRing && g.height > 2 * kRing;
    if (!g.valid) return g;
    g.n_cols = std::max(1, g.width / kCellSize);
    g.n_rows = std::max(1, g.height / kCellSize);
    g.w_cell = static_cast<int>(std::ceil(static_cast<float>(g.width) / static_cast<float>(g.n_cols)));
    g.h_cell = static_cast<int>(std::ceil(static_cast<float>(g.height) / static_cast<float>(g.n_rows)));
    return g;
  }
  /// Window rows [y0, y1) of cell row i; false where ORB-SLAM3 skips the row (`iniY >= maxBorderY − 3`).
  [[nodiscard]] bool row_window(int i, int& y0, int& y1) const {
    y0 = min_border + i * h_cell;
    if (y0 >= max_y - 3) return false;
    y1 = std::min(y0 + h_cell + kOverlap, max_y);
    return true;
  }
  /// Window columns [x0, x1) of cell column j; false where ORB-SLAM3 skips it (`iniX >= maxBorderX − 6`).
  [[nodiscard]] bool col_window(int j, int& x0, int& x1) const {
    x0 = min_border + j * w_cell;
    if (x0 >= max_x - 6) return false;
    x1 = std::min(x0 + w_cell + kOverlap, max_x);
    return true;
  }
};

namespace detail {

/// The 16-pixel Bresenham circle of radius 3 of FAST-9/16 (Rosten & Drummond 2006), in cyclic order.
inline constexpr std::array<std::array<int, 2>, 16> kFastCircle = {{{3, 0}, {3, 1}, {2, 2}, {1, 3},
                                                                    {0, 3}, {-1, 3}, {-2, 2}, {-3, 1},
                                                                    {-3, 0}, {-3, -1}, {-2, -2}, {-1, -3},
                                                                    {0, -3}, {1, -3}, {2, -2}, {3, -1}}};

/// The FAST-9/16 score of the pixel at `p` (row stride `step`): S = max(A, B) − 1, where A is the largest
/// min(I(p) − I(c)) and B the largest min(I(c) − I(p)) over the 16 arcs of 9 contiguous circle pixels c. The
/// segment test at threshold t passes iff S ≥ t, and for such corners S is the response cv::FAST's
/// non-maximum suppression ranks them by (its `cornerScore`, which starts from t and so returns max(t, A, B) − 1
/// = S): the score does not depend on the threshold. tests/features checks S against cv::FAST's responses.
[[nodiscard]] inline int fast_score(const std::uint8_t* p, std::ptrdiff_t step) {
  // d over the circle, extended cyclically so that every arc of 9 is a plain run d[k..k+8], k < 16.
  int d[25];
  const int v = p[0];
  for (std::size_t k = 0; k < 16; ++k) d[k] = v - p[kFastCircle[k][1] * step + kFastCircle[k][0]];
  for (std::size_t k = 16; k < 25; ++k) d[k] = d[k - 16];
  // Arcs starting at k and k+1 share d[k+1..k+8]: one 8-run min serves both.
  auto best_arc = [&d](int sign) {
    int best = -1000;
    for (std::size_t k = 0; k < 16; k += 2) {
      int mn = sign * d[k + 1];
      for (std::size_t m = k + 2; m <= k + 8; ++m) mn = std::min(mn, sign * d[m]);
      best = std::max(best, std::max(std::min(mn, sign * d[k]), std::min(mn, sign * d[k + 9])));
    }
    return best;
  };
  // At most one polarity can hold an arc of 9 with a positive minimum (two arcs of 9 on 16 pixels overlap), so
  // once A > 0 (an arc all darker than the centre) B < 0 < A and the other polarity need not be scanned.
  const int a = best_arc(+1);
  if (a > 0) return a - 1;
  return std::max(a, best_arc(-1)) - 1;
}

/// Masked FAST scores of `n` consecutive pixels of one row, `p[0..n)`: `out[i]` = `fast_score(p + i)` where that
/// is ≥ `th` (the pixel is a corner at threshold `th`), else 0. Scalar version (the reference of
/// `fast_score_row`). Reads up to 3 px around every pixel.
inline void fast_score_row_scalar(const std::uint8_t* p, int n, std::ptrdiff_t step, int th, std::uint8_t* out) {
  for (int i = 0; i < n; ++i) {
    const int s = fast_score(p + i, step);
    out[i] = s >= th ? static_cast<std::uint8_t>(std::min(s, 255)) : std::uint8_t{0};
  }
}

/// The 16 circle offsets of FAST-9/16 for rows `step` bytes apart.
struct FastCircleOffsets {
  std::ptrdiff_t ofs[16];
  explicit FastCircleOffsets(std::ptrdiff_t step) {
    for (std::size_t k = 0; k < 16; ++k) ofs[k] = kFastCircle[k][1] * step + kFastCircle[k][0];
  }
};

#if defined(__SSE2__)
/// The compass pixels (0, 4, 8, 12) of 16 consecutive pixels, reduced for FAST's pre-test (the one cv::FAST also
/// makes): a corner has 9 contiguous circle pixels beyond the threshold on one side, and any 9 contiguous circle
/// pixels include two consecutive compass pixels. `bright` = the largest min of two consecutive compass pixels,
/// `dark` = the least max of two.
struct FastCompassSse2 {
  __m128i centre, bright, dark;
  FastCompassSse2(const std::uint8_t* p, const FastCircleOffsets& c) {
    auto at = [&](int k) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + c.ofs[k])); };
    centre = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    const __m128i c0 = at(0), c4 = at(4), c8 = at(8), c12 = at(12);
    bright = _mm_max_epu8(_mm_max_epu8(_mm_min_epu8(c0, c4), _mm_min_epu8(c4, c8)),
                          _mm_max_epu8(_mm_min_epu8(c8, c12), _mm_min_epu8(c12, c0)));
    dark = _mm_min_epu8(_mm_min_epu8(_mm_max_epu8(c0, c4), _mm_max_epu8(c4, c8)),
                        _mm_min_epu8(_mm_max_epu8(c8, c12), _mm_max_epu8(c12, c0)));
  }
  /// False when no lane can be a corner at threshold `th`: no two consecutive compass pixels brighter than
  /// centre + th or darker than centre − th (the saturations are harmless: centre + th ≥ 255 leaves no brighter
  /// pixel, centre − th ≤ 0 no darker one).
  [[nodiscard]] bool may_pass(__m128i th) const {
    const __m128i beyond = _mm_or_si128(_mm_subs_epu8(bright, _mm_adds_epu8(centre, th)),
                                        _mm_subs_epu8(_mm_subs_epu8(centre, th), dark));
    return _mm_movemask_epi8(_mm_cmpeq_epi8(beyond, _mm_setzero_si128())) != 0xFFFF;
  }
};

/// FAST scores of the 16 pixels p[0..16) (SSE2, 16 uint8 lanes; `v` = p[0..16)): S where S ≥ `keep_th`, else 0,
/// with S = max(A, B) − 1 as `fast_score`, computed from saturating differences (they give max(A, 0) and
/// max(B, 0), so the same S wherever S ≥ 1; every threshold is ≥ 1).
inline __m128i fast_score_block_sse2(const std::uint8_t* p, __m128i v, const FastCircleOffsets& c, __m128i keep_th) {
  __m128i dp[16], dn[16];  // max(centre − circle, 0), max(circle − centre, 0)
  for (int k = 0; k < 16; ++k) {
    const __m128i ck = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + c.ofs[k]));
    dp[k] = _mm_subs_epu8(v, ck);
    dn[k] = _mm_subs_epu8(ck, v);
  }
  // Largest minimum over the 16 arcs of 9: the runs of 8 starting at odd k (d[k..k+7]) by doubling, each then
  // extended by one pixel on either side (the arcs starting at k − 1 and at k).
  auto best_arc = [](const __m128i* d) {
    __m128i m2[8], m4[8], m8[8];
    for (int i = 0; i < 8; ++i) m2[i] = _mm_min_epu8(d[2 * i + 1], d[(2 * i + 2) & 15]);  // d[k..k+1], k = 2i+1
    for (int i = 0; i < 8; ++i) m4[i] = _mm_min_epu8(m2[i], m2[(i + 1) & 7]);              // d[k..k+3]
    for (int i = 0; i < 8; ++i) m8[i] = _mm_min_epu8(m4[i], m4[(i + 2) & 7]);              // d[k..k+7]
    // max(min(m, a), min(m, b)) = min(m, max(a, b)).
    __m128i best = _mm_setzero_si128();
    for (int i = 0; i < 8; ++i) best = _mm_max_epu8(best, _mm_min_epu8(m8[i], _mm_max_epu8(d[2 * i], d[(2 * i + 9) & 15])));
    return best;
  };
  const __m128i ab = _mm_max_epu8(best_arc(dp), best_arc(dn));  // max(A, B, 0)
  // S = max(A, B) − 1, kept where S ≥ keep_th, i.e. where max(A, B) − keep_th > 0.
  const __m128i drop = _mm_cmpeq_epi8(_mm_subs_epu8(ab, keep_th), _mm_setzero_si128());
  return _mm_andnot_si128(drop, _mm_subs_epu8(ab, _mm_set1_epi8(1)));
}

inline __m128i fast_threshold_sse2(int th) { return _mm_set1_epi8(static_cast<char>(static_cast<std::uint8_t>(th))); }

/// `fast_score_row` of 16 pixels: the compass test at th, then the scores where it passes.
inline __m128i fast_score_row_block_sse2(const std::uint8_t* p, const FastCircleOffsets& c, __m128i th) {
  const FastCompassSse2 q(p, c);
  return q.may_pass(th) ? fast_score_block_sse2(p, q.centre, c, th) : _mm_setzero_si128();
}
#endif

#if defined(__SSE2__)
/// Sets bit b of the bit array `words`.
inline void set_block_bit(std::uint64_t* words, int b) { words[b >> 6] |= std::uint64_t{1} << (b & 63); }

/// Scores block `b` of a row (the last, partial block is scored on the row's last 16 px and stores only the
/// pixels no other block covers). `src`, `dst`: the row's first pixel and its place in the score map; `w` the
/// row's width (≥ 16).
inline void fast_score_block_into_sse2(const std::uint8_t* src, std::uint8_t* dst, int w, int b, __m128i v,
                                       const FastCircleOffsets& c, __m128i keep_th) {
  const int x = 16 * b;
  if (x + 16 <= w) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x), fast_score_block_sse2(src + x, v, c, keep_th));
    return;
  }
  alignas(16) std::uint8_t tail[16];
  _mm_store_si128(reinterpret_cast<__m128i*>(tail), fast_score_block_sse2(src + w - 16, v, c, keep_th));
  std::copy(tail + 16 - (w - x), tail + 16, dst + x);
}

/// Zeroes block `b` of a row's scores (of the last, partial block only the pixels no other block covers).
inline void store_block_zero(std::uint8_t* dst, int w, int b) {
  const int x = 16 * b;
  if (x + 16 <= w) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x), _mm_setzero_si128());
  } else {
    std::fill(dst + x, dst + w, std::uint8_t{0});
  }
}

/// The first pass of `detect_fast_cells_row` over one row of `w` ≥ 16 px: every 16-px block that passes the compass
/// test at `ini` is scored (S kept down to `keep`) and gets its bit in `scored`; the others are set to 0 and get their
/// bit in `pending` where they pass the test at `keep` (when `keep` < `ini`, `two_thresholds`): they hold no
/// corner at `ini` but may at `keep`. `scored`, `pending`: (n_blocks + 63) / 64 zeroed words.
inline void fast_first_pass_row_sse2(const std::uint8_t* src, std::uint8_t* dst, int w, const FastCircleOffsets& c,
                                     __m128i ini, __m128i keep, bool two_thresholds, std::uint64_t* scored,
                                     std::uint64_t* pending, int b_begin = 0) {
  const int n_blocks = (w + 15) / 16;
  for (int b = b_begin; b < n_blocks; ++b) {
    const std::uint8_t* p = src + std::min(16 * b, w - 16);
    const FastCompassSse2 q(p, c);
    if (q.may_pass(ini)) {
      fast_score_block_into_sse2(src, dst, w, b, q.centre, c, keep);
      set_block_bit(scored, b);
      continue;
    }
    store_block_zero(dst, w, b);
    if (two_thresholds && q.may_pass(keep)) set_block_bit(pending, b);
  }
}
#endif

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__)) && defined(__SSE2__)
#define FLOWSLAM_FAST_AVX2 1
/// Whether this CPU (and OS) runs AVX2: the FAST first pass then takes 32 px at a time (same results).
[[nodiscard]] inline bool fast_avx2_available() {
  static const bool ok = [] {
    __builtin_cpu_init();  // harmless when already done; needed if this first runs in an early static constructor
    return __builtin_cpu_supports("avx2") != 0;
  }();
  return ok;
}

/// `fast_first_pass_row_sse2` with AVX2, 32 px (two blocks) at a time where both blocks are whole: the same
/// saturating arithmetic on 32 lanes, so the same scores. Compiled for AVX2 by a function attribute and called
/// only where `fast_avx2_available()`, so that the library needs no -mavx2.
__attribute__((target("avx2"))) inline void fast_first_pass_row_avx2(const std::uint8_t* src, std::uint8_t* dst, int w,
                                                                      const FastCircleOffsets& c, __m128i ini128,
                                                                      __m128i keep128, bool two_thresholds,
                                                                      std::uint64_t* scored, std::uint64_t* pending) {
  const int n_whole = w / 16;
  const __m256i ini = _mm256_broadcastsi128_si256(ini128), keep = _mm256_broadcastsi128_si256(keep128);
  const __m256i zero = _mm256_setzero_si256();
  int b = 0;
  for (; b + 2 <= n_whole; b += 2) {
    const std::uint8_t* p = src + 16 * b;
    const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    const __m256i c0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + c.ofs[0]));
    const __m256i c4 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + c.ofs[4]));
    const __m256i c8 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + c.ofs[8]));
    const __m256i c12 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + c.ofs[12]));
    const __m256i bright = _mm256_max_epu8(_mm256_max_epu8(_mm256_min_epu8(c0, c4), _mm256_min_epu8(c4, c8)),
                                           _mm256_max_epu8(_mm256_min_epu8(c8, c12), _mm256_min_epu8(c12, c0)));
    const __m256i dark = _mm256_min_epu8(_mm256_min_epu8(_mm256_max_epu8(c0, c4), _mm256_max_epu8(c4, c8)),
                                         _mm256_min_epu8(_mm256_max_epu8(c8, c12), _mm256_max_epu8(c12, c0)));
    // Lanes that pass the compass test at ini / keep (see FastCompassSse2::may_pass).
    const unsigned at_ini = ~static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpeq_epi8(
        _mm256_or_si256(_mm256_subs_epu8(bright, _mm256_adds_epu8(v, ini)), _mm256_subs_epu8(_mm256_subs_epu8(v, ini), dark)),
        zero)));
    if (at_ini == 0U) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + 16 * b), zero);
      const unsigned at_keep =
          two_thresholds ? ~static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpeq_epi8(
                               _mm256_or_si256(_mm256_subs_epu8(bright, _mm256_adds_epu8(v, keep)),
                                               _mm256_subs_epu8(_mm256_subs_epu8(v, keep), dark)),
                               zero)))
                         : 0U;
      if ((at_keep & 0xFFFFU) != 0U) set_block_bit(pending, b);
      if ((at_keep >> 16) != 0U) set_block_bit(pending, b + 1);
      continue;
    }
    __m256i dp[16], dn[16];
    for (int k = 0; k < 16; ++k) {
      const __m256i ck = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + c.ofs[k]));
      dp[k] = _mm256_subs_epu8(v, ck);
      dn[k] = _mm256_subs_epu8(ck, v);
    }
    __m256i best[2];  // the same arcs of 9 as fast_score_block_sse2, for dp and dn
    for (int pol = 0; pol < 2; ++pol) {
      const __m256i* d = pol == 0 ? dp : dn;
      __m256i m2[8], m4[8], m8[8];
      for (int i = 0; i < 8; ++i) m2[i] = _mm256_min_epu8(d[2 * i + 1], d[(2 * i + 2) & 15]);
      for (int i = 0; i < 8; ++i) m4[i] = _mm256_min_epu8(m2[i], m2[(i + 1) & 7]);
      for (int i = 0; i < 8; ++i) m8[i] = _mm256_min_epu8(m4[i], m4[(i + 2) & 7]);
      best[pol] = _mm256_setzero_si256();
      for (int i = 0; i < 8; ++i) {
        best[pol] = _mm256_max_epu8(best[pol], _mm256_min_epu8(m8[i], _mm256_max_epu8(d[2 * i], d[(2 * i + 9) & 15])));
      }
    }
    const __m256i ab = _mm256_max_epu8(best[0], best[1]);
    const __m256i drop = _mm256_cmpeq_epi8(_mm256_subs_epu8(ab, keep), zero);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + 16 * b),
                        _mm256_andnot_si256(drop, _mm256_subs_epu8(ab, _mm256_set1_epi8(1))));
    set_block_bit(scored, b);  // both halves scored exactly
    set_block_bit(scored, b + 1);
  }
  // The odd whole block and the partial one.
  fast_first_pass_row_sse2(src, dst, w, c, ini128, keep128, two_thresholds, scored, pending, b);
}
#endif

/// `fast_score_row_scalar`, 16 pixels at a time with SSE2 where available (bit-identical: tests/features checks
/// it). Written by hand for speed: cv::FAST gives no score for corners it does not suppress (and suppresses within
/// one window only), while ORB-SLAM3's cells need the scores of every cell's corners at two thresholds.
inline void fast_score_row(const std::uint8_t* p, int n, std::ptrdiff_t step, int th, std::uint8_t* out) {
#if defined(__SSE2__)
  if (n >= 16) {
    const FastCircleOffsets c(step);
    const __m128i thv = fast_threshold_sse2(th);
    int x = 0;
    for (; x + 16 <= n; x += 16) {
      _mm_storeu_si128(reinterpret_cast<__m128i*>(out + x), fast_score_row_block_sse2(p + x, c, thv));
    }
    if (x < n) {  // the tail: the last 16 pixels, of which the ones not yet written are stored
      alignas(16) std::uint8_t tail[16];
      _mm_store_si128(reinterpret_cast<__m128i*>(tail), fast_score_row_block_sse2(p + n - 16, c, thv));
      std::copy(tail + 16 - (n - x), tail + 16, out + x);
    }
    return;
  }
#endif
  fast_score_row_scalar(p, n, step, th, out);
}

}  // namespace detail

/// ORB-SLAM3's per-cell FAST, done literally: in each cell window of row `i`, cv::FAST with non-maximum
/// suppression at `ini_th`, again at `min_th` where that returns nothing. Appends the corners to `out` in
/// cell order (left to right) and, within a cell, in cv::FAST's order (row-major), in *area* coordinates
/// (level pixels − min_border), with cv::FAST's response. This is the reference `detect_fast_cells_row`
/// reproduces (several times faster).
inline void detect_fast_cells_row_reference(const cv::Mat& level, const FastCellGrid& g, int i, int ini_th,
                                            int min_th, std::vector<cv::KeyPoint>& out) {
  int y0 = 0, y1 = 0;
  if (!g.valid || !g.row_window(i, y0, y1)) return;
  std::vector<cv::KeyPoint> cell;
  for (int j = 0; j < g.n_cols; ++j) {
    int x0 = 0, x1 = 0;
    if (!g.col_window(j, x0, x1)) continue;
    const cv::Mat win = level(cv::Range(y0, y1), cv::Range(x0, x1));
    cv::FAST(win, cell, ini_th, true);
    if (cell.empty()) cv::FAST(win, cell, min_th, true);
    for (auto kp : cell) {
      kp.pt.x += static_cast<float>(j * g.w_cell);
      kp.pt.y += static_cast<float>(i * g.h_cell);
      out.push_back(kp);
    }
  }
}

/// Scratch buffers of `detect_fast_cells_row` (one per concurrent call).
struct FastRowScratch {
  /// FAST scores of the row's cell interiors, 0 below `min_th` (see `detect_fast_cells_row`), with a zero margin of
  /// one pixel above, below and to the left, and 16 bytes to the right (block reads).
  std::vector<std::uint8_t> score;
  /// Per row, bit arrays over the 16-px blocks: scored (S kept down to min_th), pending (not scored; no S ≥ ini_th,
  /// maybe S ≥ min_th).
  std::vector<std::uint64_t> scored, pending;
  std::vector<std::uint64_t> fallback_blocks;  ///< blocks that overlap a fallback cell
  /// Per block, 16 lanes each: 0xFF where the left (`edge_l`) / right (`edge_r`) neighbour column belongs to
  /// another cell; `fallback_lanes`: 0xFF in the columns of fallback cells.
  std::vector<std::uint8_t> edge_l, edge_r, fallback_lanes;
  std::vector<int> cell_x0, cell_x1;  ///< interior columns [x0, x1) of each cell, level pixels (empty: x0 == x1)
  std::vector<int> col_cell;          ///< the cell of each column of the row's interiors
  std::vector<std::vector<cv::KeyPoint>> cell_out;
};

/// The same corners as `detect_fast_cells_row_reference`, bit for bit and in the same order, computed from one
/// FAST score map of the row instead of one or two cv::FAST calls per cell.
///
/// Why it is exact: the segment test is per pixel and passes at threshold t iff the FAST score S ≥ t
/// (`detail::fast_score`, which is also cv::FAST's response), so the corners of any window at t are the pixels of
/// its interior with S ≥ t. cv::FAST's suppression inside one window keeps a corner when its score is strictly
/// greater than those of its 8 neighbours, a neighbour counting as 0 when it is not a corner at t or lies outside
/// the window's interior; a neighbour with S < t is below the corner's own S ≥ t anyway, so only the neighbours
/// outside the interior need the special case. The interiors of the cells' windows tile the row
/// (`FastCellGrid`), so the scores of the whole row are computed once in 16-px blocks
/// (`detail::fast_score_block_sse2`: every block that passes the compass test at `ini_th` is scored, S kept down
/// to `min_th`), the rule is evaluated per cell at `ini_th`, and in the cells where no corner survives it is
/// evaluated again at `min_th` after scoring the blocks the first pass skipped that pass the compass test at
/// `min_th`. Corners come out per cell in row-major order, as cv::FAST emits them. This replaces ORB-SLAM3's
/// per-cell calls for speed only (their overhead, the 6-px window overlaps and cv::FAST's scoring cost more than
/// the detection); tests/features checks it against the literal version on several images and threshold pairs.
inline void detect_fast_cells_row(const cv::Mat& level, const FastCellGrid& g, int i, int ini_th, int min_th,
                                  FastRowScratch& s, std::vector<cv::KeyPoint>& out) {
  int y0 = 0, y1 = 0;
  if (!g.valid || !g.row_window(i, y0, y1)) return;
  constexpr int r = FastCellGrid::kRing;
  const int iy0 = y0 + r, iy1 = y1 - r;  // the interior rows, level pixels
  if (iy1 <= iy0) return;
  min_th = std::min(min_th, ini_th);
  const auto n_cols = static_cast<std::size_t>(g.n_cols);
  s.cell_x0.assign(n_cols, 0);
  s.cell_x1.assign(n_cols, 0);
  s.cell_out.resize(n_cols);
  int x_begin = -1, x_end = -1;
  for (std::size_t j = 0; j < n_cols; ++j) {
    s.cell_out[j].clear();
    int x0 = 0, x1 = 0;
    if (!g.col_window(static_cast<int>(j), x0, x1) || x1 - x0 <= 2 * r) continue;
    s.cell_x0[j] = x0 + r;
    s.cell_x1[j] = x1 - r;
    if (x_begin < 0) x_begin = x0 + r;
    x_end = x1 - r;
  }
  if (x_begin < 0) return;
  const int h = iy1 - iy0, w = x_end - x_begin;
  const int n_blocks = (w + 15) / 16;
  s.col_cell.assign(static_cast<std::size_t>(16 * n_blocks), 0);
  s.edge_l.assign(static_cast<std::size_t>(16 * n_blocks), 0);
  s.edge_r.assign(static_cast<std::size_t>(16 * n_blocks), 0);
  for (std::size_t j = 0; j < n_cols; ++j) {
    if (s.cell_x1[j] <= s.cell_x0[j]) continue;
    const int a = s.cell_x0[j] - x_begin, b = s.cell_x1[j] - x_begin;
    std::fill(s.col_cell.begin() + a, s.col_cell.begin() + b, static_cast<int>(j));
    s.edge_l[static_cast<std::size_t>(a)] = 0xFF;      // its left neighbour is in another cell
    s.edge_r[static_cast<std::size_t>(b - 1)] = 0xFF;  // its right neighbour is in another cell
  }
  const auto bs = static_cast<std::ptrdiff_t>(w + 1 + 16);  // buffer stride: 1 left margin, 16 right
  s.score.resize(static_cast<std::size_t>(bs * (h + 2)));
  std::uint8_t* const buf = s.score.data();
  auto at = [&](int y, int x) { return buf + bs * (y - iy0 + 1) + (x - x_begin + 1); };  // level pixel → buffer
  // The margins are 0; the scores themselves are all written below.
  std::fill(buf, buf + bs, std::uint8_t{0});
  std::fill(buf + bs * (h + 1), buf + bs * (h + 2), std::uint8_t{0});
  for (int y = iy0; y < iy1; ++y) {
    std::uint8_t* row = at(y, x_begin);
    row[-1] = 0;
    std::fill(row + w, row + w + 16, std::uint8_t{0});
  }
  const auto step = static_cast<std::ptrdiff_t>(level.step1());

  // Appends the corner at level (x, y) with score v to its cell's list (area coordinates: level − min_border).
  auto emit = [&](int x, int y, int v) {
    s.cell_out[static_cast<std::size_t>(s.col_cell[static_cast<std::size_t>(x - x_begin)])].emplace_back(
        cv::Point2f(static_cast<float>(x - g.min_border), static_cast<float>(y - g.min_border)), 7.0f, -1.0f,
        static_cast<float>(v));
  };
#if defined(__SSE2__)
  if (w >= 16) {
    const int words = (n_blocks + 63) / 64;
    s.scored.assign(static_cast<std::size_t>(h * words), 0);
    s.pending.assign(static_cast<std::size_t>(h * words), 0);
    const detail::FastCircleOffsets circle(step);
    const __m128i ini = detail::fast_threshold_sse2(ini_th), keep = detail::fast_threshold_sse2(min_th);
#if defined(FLOWSLAM_FAST_AVX2)
    const bool avx2 = detail::fast_avx2_available();
#endif
    for (int y = iy0; y < iy1; ++y) {
      const std::uint8_t* src = level.ptr<std::uint8_t>(y) + x_begin;
      std::uint64_t* sc = s.scored.data() + static_cast<std::ptrdiff_t>(y - iy0) * words;
      std::uint64_t* pe = s.pending.data() + static_cast<std::ptrdiff_t>(y - iy0) * words;
#if defined(FLOWSLAM_FAST_AVX2)
      if (avx2) {
        detail::fast_first_pass_row_avx2(src, at(y, x_begin), w, circle, ini, keep, min_th < ini_th, sc, pe);
        continue;
      }
#endif
      detail::fast_first_pass_row_sse2(src, at(y, x_begin), w, circle, ini, keep, min_th < ini_th, sc, pe);
    }
    // cv::FAST's suppression at threshold th over the scored blocks of `blocks` (all blocks when null), in the
    // lanes of `lanes` (all when null), row by row: lanes with S ≥ th above their in-cell neighbours (a neighbour
    // column in another cell does not count). Row by row and left to right, so each cell's corners come out in
    // cv::FAST's order.
    auto suppress = [&](int th, const std::uint64_t* blocks, const std::uint8_t* lanes) {
      const __m128i thv = detail::fast_threshold_sse2(th), zero = _mm_setzero_si128();
      auto ld = [](const std::uint8_t* a) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(a)); };
      for (int y = iy0; y < iy1; ++y) {
        const std::uint64_t* sc = s.scored.data() + static_cast<std::ptrdiff_t>(y - iy0) * words;
        const std::uint8_t* row = at(y, x_begin);
        for (int wd = 0; wd < words; ++wd) {
          std::uint64_t m = sc[wd] & (blocks != nullptr ? blocks[wd] : ~std::uint64_t{0});
          while (m != 0U) {
            const int b = 64 * wd + std::countr_zero(m);
            m &= m - 1U;
            const std::uint8_t* q = row + 16 * b;
            const __m128i cur = ld(q);
            __m128i is_corner = _mm_cmpeq_epi8(_mm_max_epu8(cur, thv), cur);  // cur ≥ th (0 in the tail's margin)
            if (lanes != nullptr) is_corner = _mm_and_si128(is_corner, ld(lanes + 16 * b));
            if (_mm_movemask_epi8(is_corner) == 0) continue;
            const __m128i up_down = _mm_max_epu8(ld(q - bs), ld(q + bs));
            const __m128i left = _mm_max_epu8(_mm_max_epu8(ld(q - bs - 1), ld(q - 1)), ld(q + bs - 1));
            const __m128i right = _mm_max_epu8(_mm_max_epu8(ld(q - bs + 1), ld(q + 1)), ld(q + bs + 1));
            // Lanes where cur ≤ a neighbour that counts.
            __m128i lost = _mm_cmpeq_epi8(_mm_subs_epu8(cur, up_down), zero);
            lost = _mm_or_si128(lost, _mm_andnot_si128(ld(s.edge_l.data() + 16 * b), _mm_cmpeq_epi8(_mm_subs_epu8(cur, left), zero)));
            lost = _mm_or_si128(lost, _mm_andnot_si128(ld(s.edge_r.data() + 16 * b), _mm_cmpeq_epi8(_mm_subs_epu8(cur, right), zero)));
            auto bits = static_cast<unsigned>(_mm_movemask_epi8(_mm_andnot_si128(lost, is_corner)));
            while (bits != 0U) {
              const int lane = std::countr_zero(bits);
              emit(x_begin + 16 * b + lane, y, q[lane]);
              bits &= bits - 1U;
            }
          }
        }
      }
    };
    suppress(ini_th, nullptr, nullptr);
    if (min_th < ini_th) {
      // Cells without a corner at ini_th: score the blocks the first pass skipped that may hold corners at
      // min_th, then suppress at min_th in those cells' columns.
      s.fallback_blocks.assign(static_cast<std::size_t>(words), 0);
      s.fallback_lanes.assign(static_cast<std::size_t>(16 * n_blocks), 0);
      bool any = false;
      for (std::size_t j = 0; j < n_cols; ++j) {
        if (s.cell_x1[j] <= s.cell_x0[j] || !s.cell_out[j].empty()) continue;
        any = true;
        const int a = s.cell_x0[j] - x_begin, b = s.cell_x1[j] - x_begin;
        std::fill(s.fallback_lanes.begin() + a, s.fallback_lanes.begin() + b, std::uint8_t{0xFF});
        for (int blk = a / 16; blk <= (b - 1) / 16; ++blk) detail::set_block_bit(s.fallback_blocks.data(), blk);
      }
      if (any) {
        for (int y = iy0; y < iy1; ++y) {
          const std::uint8_t* src = level.ptr<std::uint8_t>(y) + x_begin;
          std::uint64_t* sc = s.scored.data() + static_cast<std::ptrdiff_t>(y - iy0) * words;
          const std::uint64_t* pe = s.pending.data() + static_cast<std::ptrdiff_t>(y - iy0) * words;
          for (int wd = 0; wd < words; ++wd) {
            std::uint64_t m = pe[wd] & s.fallback_blocks[static_cast<std::size_t>(wd)];
            while (m != 0U) {
              const int b = 64 * wd + std::countr_zero(m);
              m &= m - 1U;
              const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + std::min(16 * b, w - 16)));
              detail::fast_score_block_into_sse2(src, at(y, x_begin), w, b, v, circle, keep);
              detail::set_block_bit(sc, b);
            }
          }
        }
        suppress(min_th, s.fallback_blocks.data(), s.fallback_lanes.data());
      }
    }
    for (std::size_t j = 0; j < n_cols; ++j) out.insert(out.end(), s.cell_out[j].begin(), s.cell_out[j].end());
    return;
  }
#endif
  // Scalar path (rows narrower than 16 px, or no SSE2): every score exact down to min_th.
  for (int y = iy0; y < iy1; ++y) detail::fast_score_row_scalar(level.ptr<std::uint8_t>(y) + x_begin, w, step, min_th, at(y, x_begin));
  auto suppress = [&](std::size_t j, int th) {
    const int cx0 = s.cell_x0[j], cx1 = s.cell_x1[j];
    for (int y = iy0; y < iy1; ++y) {
      for (int x = cx0; x < cx1; ++x) {
        const std::uint8_t* q = at(y, x);
        const int v = *q;
        if (v < th) continue;
        bool is_max = v > q[-bs] && v > q[bs];
        if (is_max && x > cx0) is_max = v > q[-bs - 1] && v > q[-1] && v > q[bs - 1];
        if (is_max && x + 1 < cx1) is_max = v > q[-bs + 1] && v > q[1] && v > q[bs + 1];
        if (is_max) emit(x, y, v);
      }
    }
  };
  for (std::size_t j = 0; j < n_cols; ++j) {
    if (s.cell_x1[j] <= s.cell_x0[j]) continue;
    suppress(j, ini_th);
    if (s.cell_out[j].empty() && min_th < ini_th) suppress(j, min_th);
  }
  for (std::size_t j = 0; j < n_cols; ++j) out.insert(out.end(), s.cell_out[j].begin(), s.cell_out[j].end());
}

FLOWSLAM_END_NAMESPACE

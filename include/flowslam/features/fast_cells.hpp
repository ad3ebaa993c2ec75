// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: ORB-SLAM3's FAST detection in 35-px cells with the 20 → 7 threshold fallback
// (`ORBextractor::ComputeKeyPointsOctTree`, spec §2.2), and a faster exact equivalent of it.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "flowslam/version.hpp"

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

/// `fast_score` of up to 16 pixels at once (`ptrs[b]`, b < n; `out[b]` receives the score). The same
/// arithmetic laid out lane by lane (16 int16 lanes per circle pixel), so that the compiler vectorises the
/// min/max over corners with baseline SSE2; used where images have tens of thousands of corners.
inline void fast_scores16(const std::uint8_t* const* ptrs, int n, std::ptrdiff_t step, int* out) {
  constexpr int kLanes = 16;
  using I16 = std::int16_t;
  alignas(32) I16 d[25][kLanes];
  std::ptrdiff_t ofs[16];
  for (std::size_t k = 0; k < 16; ++k) ofs[k] = kFastCircle[k][1] * step + kFastCircle[k][0];
  for (int b = 0; b < kLanes; ++b) {
    const std::uint8_t* p = ptrs[b < n ? b : 0];
    const int v = p[0];
    for (std::size_t k = 0; k < 16; ++k) d[k][b] = static_cast<I16>(v - p[ofs[k]]);
  }
  for (std::size_t k = 16; k < 25; ++k) {
    for (int b = 0; b < kLanes; ++b) d[k][b] = d[k - 16][b];
  }
  alignas(32) I16 a[kLanes], c[kLanes];
  for (int b = 0; b < kLanes; ++b) {
    a[b] = -1000;  // best (largest) min(d) over the arcs: A
    c[b] = 1000;   // best (least) max(d) over the arcs: −B
  }
  for (std::size_t k = 0; k < 16; k += 2) {
    alignas(32) I16 mn[kLanes], mx[kLanes];
    for (int b = 0; b < kLanes; ++b) mn[b] = mx[b] = d[k + 1][b];
    for (std::size_t m = k + 2; m <= k + 8; ++m) {
      const I16* dm = d[m];
      for (int b = 0; b < kLanes; ++b) {
        mn[b] = dm[b] < mn[b] ? dm[b] : mn[b];
        mx[b] = dm[b] > mx[b] ? dm[b] : mx[b];
      }
    }
    const I16* d0 = d[k];
    const I16* d9 = d[k + 9];
    for (int b = 0; b < kLanes; ++b) {
      const I16 lo0 = d0[b] < mn[b] ? d0[b] : mn[b], lo9 = d9[b] < mn[b] ? d9[b] : mn[b];
      const I16 lo = lo0 > lo9 ? lo0 : lo9;
      a[b] = lo > a[b] ? lo : a[b];
      const I16 hi0 = d0[b] > mx[b] ? d0[b] : mx[b], hi9 = d9[b] > mx[b] ? d9[b] : mx[b];
      const I16 hi = hi0 < hi9 ? hi0 : hi9;
      c[b] = hi < c[b] ? hi : c[b];
    }
  }
  for (int b = 0; b < n; ++b) out[b] = std::max<int>(a[b], -c[b]) - 1;
}

}  // namespace detail

/// ORB-SLAM3's per-cell FAST, done literally: in each cell window of row `i`, cv::FAST with non-maximum
/// suppression at `ini_th`, again at `min_th` where that returns nothing. Appends the corners to `out` in
/// cell order (left to right) and, within a cell, in cv::FAST's order (row-major), in *area* coordinates
/// (level pixels − min_border), with cv::FAST's response. This is the reference `detect_fast_cells_row`
/// reproduces; it costs two to three times as much.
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

/// Scratch buffers of `detect_fast_cells_row` (one per thread).
struct FastRowScratch {
  std::vector<cv::KeyPoint> corners;  ///< segment-test corners of one cv::FAST call
  cv::Mat score;                      ///< FAST score of the corners found so far, strip coordinates (0: none)
  std::vector<std::vector<cv::Point>> cell_corners;
  std::vector<std::vector<cv::KeyPoint>> cell_out;
  std::vector<char> want;  ///< cells a scan bins corners to
};

/// The same corners as `detect_fast_cells_row_reference`, bit for bit and in the same order, from one cv::FAST
/// call per cell row at `ini_th` plus one per run of adjacent fallback cells at `min_th`, instead of one or
/// two calls per cell.
///
/// Why it is exact: the segment test is per pixel, so cv::FAST without suppression on the row's strip (or on a
/// run of adjacent cell windows) finds the same corners as on each cell window, in the union of their
/// interiors. cv::FAST's suppression inside one window keeps a corner when its score is strictly greater than
/// those of its 8 neighbours, a neighbour counting as 0 when it is not a corner at the threshold or lies outside
/// the window's interior; the score does not depend on the threshold (`detail::fast_score`). That is evaluated
/// here per cell, first at `ini_th`; cells where no corner survives are redone at `min_th`. Corners come out
/// per cell in row-major order, as cv::FAST emits them. This replaces ORB-SLAM3's per-cell calls for speed only
/// (the per-call overhead and the 6-px window overlaps cost more than the detection); tests/features checks it
/// against the literal version on several images and threshold pairs. `dense_fraction`: the corner density
/// (segment-test corners at `ini_th` per pixel of the middle cell's window) above which the row is done the
/// literal way (faster there); it changes the cost, never the result.
inline void detect_fast_cells_row(const cv::Mat& level, const FastCellGrid& g, int i, int ini_th, int min_th,
                                  FastRowScratch& s, std::vector<cv::KeyPoint>& out, double dense_fraction = 0.02) {
  int y0 = 0, y1 = 0;
  if (!g.valid || !g.row_window(i, y0, y1)) return;
  constexpr int r = FastCellGrid::kRing;
  const auto n_cols = static_cast<std::size_t>(g.n_cols);
  // Columns: from the first cell window's start to the last one's end.
  const int x_begin = g.min_border;
  int x_end = x_begin;
  for (int j = 0; j < g.n_cols; ++j) {
    int x0 = 0, x1 = 0;
    if (g.col_window(j, x0, x1)) x_end = std::max(x_end, x1);
  }
  const int sh = y1 - y0, sw = x_end - x_begin;
  if (sw <= 2 * r || sh <= 2 * r) return;
  s.score.create(sh, sw, CV_8UC1);
  s.score.setTo(0);
  s.cell_corners.resize(n_cols);
  s.cell_out.resize(n_cols);
  for (std::size_t j = 0; j < n_cols; ++j) {
    s.cell_corners[j].clear();
    s.cell_out[j].clear();
  }
  const auto step = static_cast<std::ptrdiff_t>(level.step1());

  // Segment-test corners of level columns [xa, xb) at `th`, scored and binned to the cells `want` selects
  // (cell j's interior is [3 + j·w, 3 + (j+1)·w) in strip coordinates).
  auto scan = [&](int xa, int xb, int th, const std::vector<char>& want, bool have_corners) {
    if (!have_corners) cv::FAST(level(cv::Range(y0, y1), cv::Range(xa, xb)), s.corners, th, false);
    const std::uint8_t* ptrs[16];
    cv::Point pts[16];
    int scores[16];
    int n = 0;
    auto flush = [&] {
      detail::fast_scores16(ptrs, n, step, scores);
      for (int b = 0; b < n; ++b) {
        s.score.at<std::uint8_t>(pts[b].y, pts[b].x) = static_cast<std::uint8_t>(std::clamp(scores[b], 1, 255));
      }
      n = 0;
    };
    for (const auto& kp : s.corners) {
      const int x = cvRound(kp.pt.x) + xa - x_begin, y = cvRound(kp.pt.y);  // strip coordinates
      const auto j = static_cast<std::size_t>(std::min((x - r) / g.w_cell, g.n_cols - 1));
      if (!want[j]) continue;
      s.cell_corners[j].emplace_back(x, y);
      ptrs[n] = level.ptr<std::uint8_t>(y0 + y) + x_begin + x;
      pts[n] = {x, y};
      if (++n == 16) flush();
    }
    if (n > 0) flush();
  };
  // cv::FAST's suppression of cell j at `th`, from the scores; appends to s.cell_out[j].
  auto suppress = [&](int j, int th) {
    int x0 = 0, x1 = 0;
    (void)g.col_window(j, x0, x1);
    auto& pts = s.cell_corners[static_cast<std::size_t>(j)];
    auto& dst = s.cell_out[static_cast<std::size_t>(j)];
    // cv::FAST emits a window's corners row by row, left to right.
    std::sort(pts.begin(), pts.end(), [](const cv::Point& a, const cv::Point& b) { return a.y != b.y ? a.y < b.y : a.x < b.x; });
    const int ix0 = x0 - x_begin + r, ix1 = x1 - x_begin - r, iy0 = r, iy1 = sh - r;  // the window's interior
    auto score_at = [&](int x, int y) -> int {
      if (x < ix0 || x >= ix1 || y < iy0 || y >= iy1) return 0;
      const int v = s.score.at<std::uint8_t>(y, x);
      return v >= th ? v : 0;
    };
    for (const auto& p : pts) {
      const int v = s.score.at<std::uint8_t>(p.y, p.x);
      if (v < th) continue;
      bool is_max = true;
      for (int dy = -1; dy <= 1 && is_max; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if ((dx != 0 || dy != 0) && score_at(p.x + dx, p.y + dy) >= v) {
            is_max = false;
            break;
          }
        }
      }
      if (!is_max) continue;
      // Area coordinates, as the reference (window coordinates + (j·w, i·h)): strip x, strip y + i·h.
      dst.emplace_back(cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y + i * g.h_cell)), 7.0f, -1.0f,
                       static_cast<float>(v));
    }
  };

  // Dense rows (heavily textured images: thousands of corners per row) are cheaper the literal way, where
  // OpenCV's vectorised scoring and suppression run inside each cell. The choice only affects speed (both ways
  // give the same corners); it is made from the corner density of the middle cell's window.
  {
    int px0 = 0, px1 = 0;
    if (g.col_window(g.n_cols / 2, px0, px1)) {
      cv::FAST(level(cv::Range(y0, y1), cv::Range(px0, px1)), s.corners, ini_th, false);
      if (static_cast<double>(s.corners.size()) > dense_fraction * (px1 - px0) * sh) {
        detect_fast_cells_row_reference(level, g, i, ini_th, min_th, out);
        return;
      }
    }
  }
  std::vector<char>& want = s.want;
  want.assign(n_cols, 1);
  scan(x_begin, x_end, ini_th, want, false);
  bool any_fallback = false;
  for (int j = 0; j < g.n_cols; ++j) {
    int x0 = 0, x1 = 0;
    want[static_cast<std::size_t>(j)] = 0;
    if (!g.col_window(j, x0, x1)) continue;
    suppress(j, ini_th);
    if (s.cell_out[static_cast<std::size_t>(j)].empty()) {
      want[static_cast<std::size_t>(j)] = 1;
      any_fallback = true;
    }
  }
  if (any_fallback && min_th < ini_th) {
    // Fallback cells at min_th: one cv::FAST call per run of adjacent fallback cells.
    for (std::size_t j = 0; j < n_cols; ++j) {
      if (want[j]) s.cell_corners[j].clear();
    }
    for (int j = 0; j < g.n_cols;) {
      if (!want[static_cast<std::size_t>(j)]) {
        ++j;
        continue;
      }
      int k = j;
      while (k + 1 < g.n_cols && want[static_cast<std::size_t>(k + 1)]) ++k;
      int xa = 0, xb = 0, xk0 = 0, xk1 = 0;
      (void)g.col_window(j, xa, xb);
      (void)g.col_window(k, xk0, xk1);
      scan(xa, xk1, min_th, want, false);
      for (int c = j; c <= k; ++c) suppress(c, min_th);
      j = k + 1;
    }
  }
  for (std::size_t j = 0; j < n_cols; ++j) out.insert(out.end(), s.cell_out[j].begin(), s.cell_out[j].end());
}

FLOWSLAM_END_NAMESPACE

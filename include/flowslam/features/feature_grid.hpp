// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: ORB-SLAM3's 64×48 frame grid for area queries (`Frame::AssignFeaturesToGrid`,
// `Frame::PosInGrid`, `Frame::GetFeaturesInArea`; spec §2.4).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/features/keypoint.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// The undistorted image bounds the grid spans: ORB-SLAM3 `mnMinX … mnMaxY` (the undistorted image corners;
/// [0, W] × [0, H] without distortion).
struct ImageBounds {
  float min_x = 0.0f, max_x = 0.0f, min_y = 0.0f, max_y = 0.0f;

  /// [0, width] × [0, height]: the bounds of an image without distortion.
  [[nodiscard]] static ImageBounds from_size(int width, int height) {
    return {0.0f, static_cast<float>(width), 0.0f, static_cast<float>(height)};
  }
  friend bool operator==(const ImageBounds&, const ImageBounds&) = default;
};

/// A 64 × 48 bucket grid over the (undistorted) keypoints of one frame.
///
/// A keypoint at (x, y) goes to cell (round((x − min_x)·64/(max_x − min_x)), round((y − min_y)·48/(max_y −
/// min_y))) and is left out when that falls outside 0..63 × 0..47 (ORB-SLAM3 `PosInGrid`). Cells keep the
/// keypoint indices in increasing order. Storage is one index array with per-cell offsets.
class FeatureGrid {
 public:
  /// ORB-SLAM3 `FRAME_GRID_COLS`.
  static constexpr int kCols = 64;
  /// ORB-SLAM3 `FRAME_GRID_ROWS`.
  static constexpr int kRows = 48;

  FeatureGrid() = default;

  /// Buckets `keypoints` (positions already undistorted, as ORB-SLAM3's `mvKeysUn`) over `bounds`.
  FeatureGrid(const ImageBounds& bounds, std::span<const Keypoint> keypoints) : bounds_(bounds) {
    if (!(bounds.max_x > bounds.min_x) || !(bounds.max_y > bounds.min_y)) {
      throw Error("FeatureGrid: empty image bounds");
    }
    inv_w_ = static_cast<float>(kCols) / (bounds.max_x - bounds.min_x);
    inv_h_ = static_cast<float>(kRows) / (bounds.max_y - bounds.min_y);
    pts_.reserve(keypoints.size());
    octaves_.reserve(keypoints.size());
    std::vector<int> cell_of_kp(keypoints.size(), -1);
    std::vector<std::size_t> count(kCols * kRows + 1, 0);
    for (std::size_t i = 0; i < keypoints.size(); ++i) {
      pts_.push_back(keypoints[i].pt);
      octaves_.push_back(keypoints[i].octave);
      if (const auto c = cell_of(keypoints[i].pt)) {
        cell_of_kp[i] = c->second * kCols + c->first;
        ++count[static_cast<std::size_t>(cell_of_kp[i]) + 1];
      }
    }
    start_.assign(count.begin(), count.end());
    for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    indices_.resize(start_.back());
    std::vector<std::size_t> fill(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < keypoints.size(); ++i) {
      if (cell_of_kp[i] >= 0) indices_[fill[static_cast<std::size_t>(cell_of_kp[i])]++] = i;
    }
  }

  /// The cell (column, row) of position `p`, or nullopt outside the grid (ORB-SLAM3 `PosInGrid`, std::round).
  [[nodiscard]] std::optional<std::pair<int, int>> cell_of(const Vec2f& p) const {
    const float cx = std::round((p.x() - bounds_.min_x) * inv_w_);
    const float cy = std::round((p.y() - bounds_.min_y) * inv_h_);
    if (!(cx >= 0.0f && cx < static_cast<float>(kCols) && cy >= 0.0f && cy < static_cast<float>(kRows))) {
      return std::nullopt;
    }
    return std::pair<int, int>(static_cast<int>(cx), static_cast<int>(cy));
  }

  /// The keypoint indices in cell (col, row), increasing.
  [[nodiscard]] std::span<const std::size_t> cell(int col, int row) const {
    FLOWSLAM_ASSERT(col >= 0 && col < kCols && row >= 0 && row < kRows, "FeatureGrid::cell: outside the grid");
    const auto c = static_cast<std::size_t>(row * kCols + col);
    return std::span<const std::size_t>(indices_.data() + start_[c], start_[c + 1] - start_[c]);
  }

  /// Indices of the keypoints with |x − px| < r and |y − py| < r (a square window, strict), optionally only
  /// those with min_level ≤ octave ≤ max_level (ORB-SLAM3 `GetFeaturesInArea`: the level test is on when
  /// min_level > 0 or max_level ≥ 0; a negative max_level means no upper bound). Cell order, then index order.
  [[nodiscard]] std::vector<std::size_t> features_in_area(float px, float py, float r, int min_level = -1,
                                                          int max_level = -1) const {
    std::vector<std::size_t> out;
    if (start_.empty()) return out;
    const int min_cx = std::max(0, static_cast<int>(std::floor((px - bounds_.min_x - r) * inv_w_)));
    if (min_cx >= kCols) return out;
    const int max_cx = std::min(kCols - 1, static_cast<int>(std::ceil((px - bounds_.min_x + r) * inv_w_)));
    if (max_cx < 0) return out;
    const int min_cy = std::max(0, static_cast<int>(std::floor((py - bounds_.min_y - r) * inv_h_)));
    if (min_cy >= kRows) return out;
    const int max_cy = std::min(kRows - 1, static_cast<int>(std::ceil((py - bounds_.min_y + r) * inv_h_)));
    if (max_cy < 0) return out;
    const bool check_levels = min_level > 0 || max_level >= 0;
    for (int cx = min_cx; cx <= max_cx; ++cx) {
      for (int cy = min_cy; cy <= max_cy; ++cy) {
        for (const std::size_t i : cell(cx, cy)) {
          if (check_levels) {
            if (octaves_[i] < min_level) continue;
            if (max_level >= 0 && octaves_[i] > max_level) continue;
          }
          if (std::fabs(pts_[i].x() - px) < r && std::fabs(pts_[i].y() - py) < r) out.push_back(i);
        }
      }
    }
    return out;
  }

  [[nodiscard]] const ImageBounds& bounds() const noexcept { return bounds_; }
  /// Number of keypoints given (including those outside the grid).
  [[nodiscard]] std::size_t size() const noexcept { return pts_.size(); }
  /// Number of keypoints inside the grid.
  [[nodiscard]] std::size_t n_in_grid() const noexcept { return indices_.size(); }

 private:
  ImageBounds bounds_;
  float inv_w_ = 0.0f, inv_h_ = 0.0f;
  std::vector<Vec2f> pts_;
  std::vector<int> octaves_;
  std::vector<std::size_t> start_;    // kCols·kRows + 1 offsets into indices_, cell = row·kCols + col
  std::vector<std::size_t> indices_;  // keypoint indices, cell by cell
};

FLOWSLAM_END_NAMESPACE

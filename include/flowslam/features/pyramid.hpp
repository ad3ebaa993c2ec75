// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: the ORB image pyramid (ORB-SLAM3 `ORBextractor::ComputePyramid`, spec §2.1).
#pragma once

#include <cmath>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Scale of pyramid level `level`: s(l) = scale_factor^l in float, built by repeated multiplication as
/// ORB-SLAM3 builds `mvScaleFactor` (so that level sizes and level-0 positions round the same way).
[[nodiscard]] inline float pyramid_level_scale(double scale_factor, int level) {
  float s = 1.0f;
  for (int l = 0; l < level; ++l) s *= static_cast<float>(scale_factor);
  return s;
}

/// Size of pyramid level `level` of a `base`-sized image: round(W / s(l)) × round(H / s(l)), computed as
/// ORB-SLAM3 does, W·(1/s(l)) in float (spec §2.1).
[[nodiscard]] inline cv::Size pyramid_level_size(cv::Size base, double scale_factor, int level) {
  const float inv = 1.0f / pyramid_level_scale(scale_factor, level);
  return {cvRound(static_cast<float>(base.width) * inv), cvRound(static_cast<float>(base.height) * inv)};
}

/// An image pyramid whose every level carries a `kEdgeThreshold`-pixel reflect-101 border, as ORB-SLAM3's.
///
/// Level 0 is the input; level l is a bilinear (`cv::INTER_LINEAR`) resize of level l−1, not of level 0, to
/// `pyramid_level_size`, then padded by reflect-101 (ORB-SLAM3 `ComputePyramid`).
///
/// The buffers are kept between `build` calls (no allocation per frame once the size is fixed). Copies are deep.
class ImagePyramid {
 public:
  /// ORB-SLAM3 `EDGE_THRESHOLD` = 19: the border, and the margin FAST keeps from each level's edge (spec §2.1).
  static constexpr int kEdgeThreshold = 19;

  ImagePyramid() = default;
  ImagePyramid(const ImagePyramid& o) { *this = o; }
  ImagePyramid& operator=(const ImagePyramid& o) {
    if (this == &o) return *this;
    padded_.clear();
    levels_.clear();
    for (const auto& p : o.padded_) padded_.push_back(p.clone());
    for (std::size_t l = 0; l < o.levels_.size(); ++l) levels_.push_back(view(padded_[l], o.levels_[l].size()));
    return *this;
  }
  ImagePyramid(ImagePyramid&&) noexcept = default;
  ImagePyramid& operator=(ImagePyramid&&) noexcept = default;

  /// Builds `n_levels` levels of `gray` (CV_8UC1). Levels that would be empty (tiny images) are left out, so
  /// `n_levels()` can come out smaller than asked.
  void build(const cv::Mat& gray, int n_levels, double scale_factor) {
    if (gray.empty() || gray.type() != CV_8UC1) {
      throw Error("ImagePyramid::build: expected a non-empty 8-bit single-channel image");
    }
    constexpr int b = kEdgeThreshold;
    padded_.resize(static_cast<std::size_t>(n_levels));
    levels_.resize(static_cast<std::size_t>(n_levels));
    int built = 0;
    for (int l = 0; l < n_levels; ++l) {
      const cv::Size sz = l == 0 ? gray.size() : pyramid_level_size(gray.size(), scale_factor, l);
      if (sz.width < 1 || sz.height < 1) break;
      auto& pad = padded_[static_cast<std::size_t>(l)];
      pad.create(sz.height + 2 * b, sz.width + 2 * b, CV_8UC1);
      cv::Mat lev = view(pad, sz);
      if (l == 0) {
        cv::copyMakeBorder(gray, pad, b, b, b, b, cv::BORDER_REFLECT_101);
      } else {
        cv::resize(levels_[static_cast<std::size_t>(l - 1)], lev, sz, 0.0, 0.0, cv::INTER_LINEAR);
        // The level is a ROI of `pad`: BORDER_ISOLATED extrapolates from the level alone.
        cv::copyMakeBorder(lev, pad, b, b, b, b, cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
      }
      levels_[static_cast<std::size_t>(l)] = lev;
      ++built;
    }
    padded_.resize(static_cast<std::size_t>(built));
    levels_.resize(static_cast<std::size_t>(built));
  }

  [[nodiscard]] int n_levels() const noexcept { return static_cast<int>(levels_.size()); }
  /// Level `l` without its border (a view into `padded(l)`; reading up to kEdgeThreshold px outside is valid).
  [[nodiscard]] const cv::Mat& level(int l) const { return levels_.at(static_cast<std::size_t>(l)); }
  /// Level `l` with its kEdgeThreshold-px reflect-101 border.
  [[nodiscard]] const cv::Mat& padded(int l) const { return padded_.at(static_cast<std::size_t>(l)); }

 private:
  static cv::Mat view(const cv::Mat& pad, cv::Size sz) {
    return pad(cv::Rect(kEdgeThreshold, kEdgeThreshold, sz.width, sz.height));
  }

  std::vector<cv::Mat> padded_;
  std::vector<cv::Mat> levels_;
};

FLOWSLAM_END_NAMESPACE

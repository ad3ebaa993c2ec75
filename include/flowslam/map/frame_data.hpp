// SPDX-License-Identifier: BSD-3-Clause
// flowslam/map: what a frame's image yields once (keypoints, descriptors, their geometry, grid, bag of words).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <vector>

#include "flowslam/core/types.hpp"
#include "flowslam/features/feature_grid.hpp"
#include "flowslam/features/keypoint.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// The scale pyramid of the extractor (ORB-SLAM3 mvScaleFactors, mvLevelSigma2 and their inverses).
struct ScaleLevels {
  int n_levels = 1;
  double scale_factor = 1.2;
  std::vector<double> scale;       ///< s(l) = 1.2^l
  std::vector<double> sigma2;      ///< s(l)²
  std::vector<double> inv_sigma2;  ///< 1 / s(l)²

  ScaleLevels() : ScaleLevels(8, 1.2) {}
  ScaleLevels(int levels, double factor) : n_levels(levels), scale_factor(factor) {
    for (int l = 0; l < levels; ++l) {
      const double s = std::pow(factor, l);
      scale.push_back(s);
      sigma2.push_back(s * s);
      inv_sigma2.push_back(1.0 / (s * s));
    }
  }
  [[nodiscard]] double s(int level) const { return scale.at(static_cast<std::size_t>(level)); }
  [[nodiscard]] double sig2(int level) const { return sigma2.at(static_cast<std::size_t>(level)); }
  /// ORB-SLAM3 MapPoint::PredictScale (predict_octave, features/keypoint.hpp).
  [[nodiscard]] int predict_level(double distance, double max_distance) const {
    return predict_octave(distance, max_distance, n_levels, scale_factor);
  }
};

/// Everything computed from one image and kept by its frame and, shared, by the keyframe made from it.
/// `pixels` are the raw keypoint positions every projection search and residual uses (projection goes through
/// the camera model, so any CameraModel works, fisheye included); `undistorted` are the same points on the ideal
/// pinhole with the camera's K (ORB-SLAM3 mvKeysUn; NaN where no z > 0 pre-image exists), used by the two-view
/// geometry and the epipolar test; `bearings` are the unit rays.
struct FrameData {
  Features features;
  std::vector<Vec2d> pixels;
  std::vector<Vec2d> undistorted;
  std::vector<Vec3d> bearings;  ///< zero where the pixel has no pre-image
  FeatureGrid grid;
  BowVector bow;
  FeatureVector feature_vector;
  bool has_bow = false;
  int width = 0, height = 0;

  [[nodiscard]] std::size_t size() const noexcept { return features.size(); }
  [[nodiscard]] const Keypoint& keypoint(std::size_t i) const { return features.keypoints[i]; }
  [[nodiscard]] int octave(std::size_t i) const { return features.keypoints[i].octave; }
  [[nodiscard]] bool has_bearing(std::size_t i) const { return bearings[i].squaredNorm() > 0.0; }
  /// Inside the image (ORB-SLAM3 isInFrustum's bounds test on raw pixels).
  [[nodiscard]] bool in_image(const Vec2d& uv) const {
    return uv.x() >= 0.0 && uv.x() < width && uv.y() >= 0.0 && uv.y() < height;
  }

  /// Bag of words at the node `levels_up` above the leaves (ORB-SLAM3 ComputeBoW, levelsUp 4 of L = 6).
  void compute_bow(const Vocabulary& vocabulary) {
    if (has_bow) return;
    vocabulary.transform(features.descriptors, bow, feature_vector, bow_levels_up(vocabulary));
    has_bow = true;
  }
  /// ORB-SLAM3 groups features 4 levels above the leaves of its L = 6 tree (depth 2); we keep that depth.
  [[nodiscard]] static int bow_levels_up(const Vocabulary& vocabulary) { return std::max(0, vocabulary.depth() - 2); }

  /// Fills pixels, undistorted, bearings and the grid from `features` through `camera`.
  static std::shared_ptr<FrameData> make(Features features, const AnyCamera& camera) {
    auto d = std::make_shared<FrameData>();
    d->features = std::move(features);
    d->width = camera.width();
    d->height = camera.height();
    const std::size_t n = d->features.size();
    d->pixels.resize(n);
    d->bearings.assign(n, Vec3d::Zero());
    for (std::size_t i = 0; i < n; ++i) {
      d->pixels[i] = d->features.keypoints[i].pt.cast<double>();
      if (const auto ray = camera.unproject(d->pixels[i])) d->bearings[i] = *ray;
    }
    d->undistorted = camera.undistort_points(d->pixels);
    d->grid = FeatureGrid(ImageBounds::from_size(d->width, d->height), d->features.keypoints);
    return d;
  }
};

FLOWSLAM_END_NAMESPACE

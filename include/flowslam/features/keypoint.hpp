// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: the keypoint type and the Features (keypoints + descriptors) an extractor returns.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/features/descriptor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// One detected corner, in the fields ORB-SLAM3 keeps in its `cv::KeyPoint`s.
struct Keypoint {
  /// Position in level-0 (full-resolution, as given) pixels, x right, y down; as detected (not undistorted).
  Vec2f pt = Vec2f::Zero();
  /// Orientation in degrees, [0, 360), measured from +x towards +y (image axes): the intensity-centroid angle.
  float angle = 0.0f;
  /// Detector response (the FAST score for the ORB extractor); larger is stronger.
  float response = 0.0f;
  /// Diameter of the described patch in level-0 pixels: 31·s(octave) for ORB (ORB-SLAM3 `PATCH_SIZE`).
  float size = 0.0f;
  /// Pyramid level the corner was detected and described at (0 = full resolution).
  int octave = 0;

  friend bool operator==(const Keypoint&, const Keypoint&) = default;
};

/// What a FeatureExtractor returns: `descriptors[i]` describes `keypoints[i]`; the order carries no meaning
/// beyond that pairing (ORB-SLAM3 spec §2.3).
struct Features {
  std::vector<Keypoint> keypoints;
  std::vector<Descriptor> descriptors;

  [[nodiscard]] std::size_t size() const noexcept { return keypoints.size(); }
  [[nodiscard]] bool empty() const noexcept { return keypoints.empty(); }
};

/// The keypoint as a cv::KeyPoint (pt, size, angle, response, octave).
[[nodiscard]] inline cv::KeyPoint to_cv_keypoint(const Keypoint& kp) {
  return cv::KeyPoint(cv::Point2f(kp.pt.x(), kp.pt.y()), kp.size, kp.angle, kp.response, kp.octave);
}

/// A cv::KeyPoint as a Keypoint (class_id is dropped).
[[nodiscard]] inline Keypoint from_cv_keypoint(const cv::KeyPoint& kp) {
  Keypoint out;
  out.pt = Vec2f(kp.pt.x, kp.pt.y);
  out.angle = kp.angle;
  out.response = kp.response;
  out.size = kp.size;
  out.octave = kp.octave;
  return out;
}

/// All keypoints as cv::KeyPoints (for cv::drawKeypoints, cv::undistortPoints, ...).
[[nodiscard]] inline std::vector<cv::KeyPoint> to_cv_keypoints(const std::vector<Keypoint>& kps) {
  std::vector<cv::KeyPoint> out;
  out.reserve(kps.size());
  for (const auto& kp : kps) out.push_back(to_cv_keypoint(kp));
  return out;
}

/// ORB-SLAM3 MapPoint::PredictScale: ceil(log(max_distance / distance) / log(scale_factor)) clamped to
/// [0, n_levels − 1].
///
/// max_distance is the map point's dmax = d_ref · s(octave_ref) (ORB-SLAM3 `mfMaxDistance`, spec §4.1). A distance
/// ≤ 0 (or NaN) gives the coarsest level, a NaN ratio level 0.
[[nodiscard]] inline int predict_octave(double distance, double max_distance, int n_levels, double scale_factor) {
  FLOWSLAM_ASSERT(n_levels >= 1 && scale_factor > 1.0, "predict_octave: need n_levels >= 1 and scale_factor > 1");
  if (!(distance > 0.0)) return n_levels - 1;
  const double level = std::ceil(std::log(max_distance / distance) / std::log(scale_factor));
  if (!(level >= 0.0)) return 0;  // negative, −inf (max_distance 0) or NaN
  if (level >= static_cast<double>(n_levels - 1)) return n_levels - 1;
  return static_cast<int>(level);
}

FLOWSLAM_END_NAMESPACE

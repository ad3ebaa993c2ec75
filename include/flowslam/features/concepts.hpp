// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: the FeatureExtractor concept and its contract.
//
// A feature extractor turns a grey image into keypoints with binary descriptors, and says how uncertain a
// keypoint of each pyramid level is. It is what the frontends (`OrbMatching`, and the flow frontends, which
// use it at the original resolution only) call once per frame.
//
// Contract (semantic requirements the concept cannot check; tests/features exercises them for OrbExtractor):
// - `extract(gray)` takes a CV_8UC1 image and returns `Features` with `descriptors.size() ==
//   keypoints.size()`, `descriptors[i]` describing `keypoints[i]`. A non-CV_8UC1 or empty image throws
//   flowslam::Error; an image without corners (a black frame) returns empty Features.
// - Keypoint positions are level-0 pixels of the given image; `octave` is in [0, n_levels()), `size` is the
//   described patch diameter in level-0 pixels and `angle` is in degrees, [0, 360).
// - `scale_factor(l)` is s(l) (1 at level 0, increasing); `sigma2(l)` is the variance of a level-l keypoint's
//   position in level-0 pixels² relative to level 0, s(l)² for ORB-SLAM3 (the information of a level-l
//   observation is I₂ / sigma2(l), spec, Conventions); `inv_sigma2(l) = 1 / sigma2(l)`.
// - Deterministic: the same image and configuration give identical keypoints and descriptors, bit for bit.
//
// A minimal conforming model:
// \code
//   struct GridCorners {
//     struct Config { int n_features = 500; };
//     Features extract(const cv::Mat& gray);                  // one level only
//     int n_levels() const { return 1; }
//     double scale_factor(int) const { return 1.0; }
//     double sigma2(int) const { return 1.0; }
//     double inv_sigma2(int) const { return 1.0; }
//   };
//   static_assert(FeatureExtractor<GridCorners>);
// \endcode
//
// Common mistakes: returning level coordinates instead of level-0 coordinates; returning keypoints and
// descriptors in different orders (or dropping keypoints without their descriptors, as `cv::ORB::compute`
// does near the border); using σ = s(l) where σ² = s(l)² is meant.
#pragma once

#include <concepts>

#include <opencv2/core.hpp>

#include "flowslam/features/keypoint.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A keypoint + binary-descriptor extractor with per-level uncertainty (see the contract above).
template <typename E>
concept FeatureExtractor = requires(E& e, const E& ce, const cv::Mat& gray, int level) {
  // CONFIG
  typename E::Config;
  // EXTRACTION
  { e.extract(gray) } -> std::same_as<Features>;
  // SCALE AND UNCERTAINTY PER PYRAMID LEVEL
  { ce.n_levels() } -> std::convertible_to<int>;
  { ce.scale_factor(level) } -> std::convertible_to<double>;
  { ce.sigma2(level) } -> std::convertible_to<double>;
  { ce.inv_sigma2(level) } -> std::convertible_to<double>;
};

FLOWSLAM_END_NAMESPACE

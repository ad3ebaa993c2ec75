// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: absolute pose from 3D-2D matches, EPnP inside RANSAC (OpenCV calib3d).
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/camera/concepts.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Settings of solve_pnp_ransac. The defaults are ORB-SLAM3's relocalization PnP RANSAC (p = 0.99,
/// minInliers = 10, maxIt = 300, th² = 5.991 σ² at octave 0; Tracking::Relocalization, spec §6.5).
struct PnpRansacConfig {
  int iterations = 300;                                    ///< maximum RANSAC iterations
  double reprojection_threshold_px = 2.447651936039926;  ///< √5.991: the χ²₂ 95 % gate at σ = 1 px
  int min_inliers = 10;                                    ///< fewer final inliers → no pose
  double confidence = 0.99;                                ///< RANSAC early-termination confidence
  std::uint64_t seed = 0;                                  ///< drives the sampling order (see solve_pnp_ransac)
  bool refine = true;  ///< Levenberg–Marquardt on the RANSAC inliers (cv::solvePnPRefineLM) after EPnP
};

/// The pose of the camera and the indices (ascending, into the inputs) of the matches it explains.
struct PnpResult {
  SE3d T_cam_world;
  std::vector<int> inliers;
};

/// Camera pose from world points and their raw pixels: cv::solvePnPRansac with SOLVEPNP_EPNP (Lepetit
/// et al. 2009; ORB-SLAM2's relocalization solver) on undistorted normalized coordinates (z = 1, so any
/// CameraModel works, fisheye included; matches whose ray has z ≤ 0.01 are left out), then optionally
/// LM refinement on the inliers. The pixel threshold becomes threshold / f̄ in normalized units inside
/// RANSAC (f̄ = (fx + fy) / 2); the returned inliers are re-evaluated with the final pose as the true
/// reprojection error through `camera` (project_checked), so they are consistent with that pose.
///
/// Deterministic: OpenCV's RANSAC draws from a fixed-seed cv::RNG, so the same inputs give bit-identical
/// results. To make `seed` meaningful the matches are handed to OpenCV in an order shuffled by a
/// Fisher–Yates pass over std::mt19937_64(seed) (both fully specified by the standard, unlike
/// std::shuffle), which changes the minimal sets drawn. Returns nullopt with fewer than 5 usable matches,
/// when RANSAC fails, or with fewer than min_inliers final inliers.
template <CameraModel Camera>
std::optional<PnpResult> solve_pnp_ransac(std::span<const Vec3d> points_world, std::span<const Vec2d> pixels,
                                          const Camera& camera, const PnpRansacConfig& config = {}) {
  if (points_world.size() != pixels.size()) return std::nullopt;
  const int n = static_cast<int>(points_world.size());

  std::vector<int> order(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = i;
  std::mt19937_64 rng(config.seed);
  for (int i = n - 1; i > 0; --i) std::swap(order[static_cast<std::size_t>(i)], order[rng() % (i + 1)]);

  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  object.reserve(order.size());
  image.reserve(order.size());
  for (const int i : order) {
    const auto b = camera.unproject(pixels[static_cast<std::size_t>(i)]);
    if (!b || !(b->z() > 0.01 * b->norm())) continue;
    const Vec3d& p = points_world[static_cast<std::size_t>(i)];
    object.emplace_back(p.x(), p.y(), p.z());
    image.emplace_back(b->x() / b->z(), b->y() / b->z());
  }
  if (object.size() < 5) return std::nullopt;

  const Mat3d K = camera.K();
  const double f_mean = 0.5 * (K(0, 0) + K(1, 1));
  const cv::Mat I = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat rvec, tvec;
  std::vector<int> cv_inliers;
  const bool ok = cv::solvePnPRansac(object, image, I, cv::noArray(), rvec, tvec, false, config.iterations,
                                     static_cast<float>(config.reprojection_threshold_px / f_mean),
                                     config.confidence, cv_inliers, cv::SOLVEPNP_EPNP);
  if (!ok || cv_inliers.size() < 5 || rvec.empty() || tvec.empty()) return std::nullopt;
  if (config.refine) {
    std::vector<cv::Point3d> object_in;
    std::vector<cv::Point2d> image_in;
    for (const int j : cv_inliers) {
      object_in.push_back(object[static_cast<std::size_t>(j)]);
      image_in.push_back(image[static_cast<std::size_t>(j)]);
    }
    cv::solvePnPRefineLM(object_in, image_in, I, cv::noArray(), rvec, tvec);
  }

  cv::Mat R_cv;
  cv::Rodrigues(rvec, R_cv);
  Mat3d R;
  Vec3d t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = R_cv.at<double>(r, c);
    t[r] = tvec.at<double>(r);
  }
  if (!R.allFinite() || !t.allFinite()) return std::nullopt;

  PnpResult result{SE3d(R, t), {}};
  const double th2 = config.reprojection_threshold_px * config.reprojection_threshold_px;
  for (int i = 0; i < n; ++i) {
    const auto px = camera.project_checked(result.T_cam_world * points_world[static_cast<std::size_t>(i)]);
    if (px && (*px - pixels[static_cast<std::size_t>(i)]).squaredNorm() <= th2) result.inliers.push_back(i);
  }
  if (static_cast<int>(result.inliers.size()) < config.min_inliers) return std::nullopt;
  return result;
}

FLOWSLAM_END_NAMESPACE

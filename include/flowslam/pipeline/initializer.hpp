// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: monocular two-view initialization — parallel H and F RANSAC and model selection (spec §5.1).
#pragma once

#include <cstdint>
#include <optional>
#include <random>
#include <span>
#include <thread>
#include <vector>

#include "flowslam/geometry/two_view.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3 TwoViewReconstruction settings: σ = 1 px, 200 RANSAC sets of 8, H chosen when S_H/(S_H + S_F) > 0.50.
struct InitializerConfig {
  int ransac_iterations = 200;
  double sigma = 1.0;
  double homography_ratio = 0.50;  ///< ORB-SLAM3 v1.0 (ORB-SLAM2 and the ORB-SLAM paper: 0.40; issue #657)
  std::uint64_t seed = 0;          ///< ORB-SLAM3 seeds its RNG with 0
  bool parallel = true;            ///< H on a second thread, as ORB-SLAM3 (results do not depend on it)
  TwoViewConfig reconstruction{};
};

/// Result of a successful two-view initialization.
struct InitializationResult {
  TwoViewReconstruction reconstruction;  ///< T_cam2_cam1 (unit translation), points in camera 1, triangulated mask
  bool homography = false;               ///< which model was selected
  double homography_ratio = 0.0;         ///< S_H / (S_H + S_F)
};

/// Chooses H or F from the same `ransac_iterations` minimal sets of 8 matches (drawn without replacement inside a
/// set, from a std::mt19937_64(seed) by integer arithmetic — ORB-SLAM3's DUtils::Random is not portable), then
/// reconstructs with ORB-SLAM3's ReconstructH / ReconstructF rules. `pts1`/`pts2` are pinhole pixels (undistorted
/// with K). Returns nullopt when both scores are 0 or the selected model's reconstruction is rejected.
///
/// One deliberate difference: each minimal set is normalized by its own 8 points (Hartley's normalized 8-point),
/// while ORB-SLAM3 normalizes all of a frame's keypoints once and reuses that for every set. The two differ only in
/// the rank-2 projection of F (and the conditioning of H's DLT); with ORB-SLAM3's way, one of the 16 synthetic
/// planar scenes of tests/pipeline/test_initializer.cpp initializes at v1.0's 0.50 ratio through a wrong F
/// (6.3° rotation, 51° translation-direction error) instead of waiting, and the general scenes' minimal models are
/// coarser (worst rotation 1.55° vs 1.29°). Hospital P000 initializes at frame 25 either way.
inline std::optional<InitializationResult> initialize_two_view(std::span<const Vec2d> pts1, std::span<const Vec2d> pts2,
                                                               const Mat3d& K, const InitializerConfig& config = {}) {
  const std::size_t n = pts1.size();
  if (n < 8 || pts2.size() != n) return std::nullopt;
  std::mt19937_64 rng(config.seed);
  std::vector<std::array<std::size_t, 8>> sets(static_cast<std::size_t>(config.ransac_iterations));
  std::vector<std::size_t> pool(n);
  for (auto& set : sets) {
    for (std::size_t i = 0; i < n; ++i) pool[i] = i;
    std::size_t left = n;
    for (std::size_t j = 0; j < 8; ++j) {
      const std::size_t r = static_cast<std::size_t>(rng() % left);
      set[j] = pool[r];
      pool[r] = pool[--left];
    }
  }
  auto ransac = [&](bool homography) {
    ModelScore best;
    Mat3d best_model = Mat3d::Zero();
    std::array<Vec2d, 8> a, b;
    for (const auto& set : sets) {
      for (std::size_t j = 0; j < 8; ++j) {
        a[j] = pts1[set[j]];
        b[j] = pts2[set[j]];
      }
      const auto model = homography ? compute_homography(a, b) : compute_fundamental(a, b);
      if (!model) continue;
      ModelScore s = homography ? score_homography(*model, pts1, pts2, config.sigma)
                                : score_fundamental(*model, pts1, pts2, config.sigma);
      if (s.score > best.score) {
        best = std::move(s);
        best_model = *model;
      }
    }
    return std::pair<ModelScore, Mat3d>(std::move(best), best_model);
  };
  std::pair<ModelScore, Mat3d> h, f;
  if (config.parallel) {
    std::thread th([&] { h = ransac(true); });
    f = ransac(false);
    th.join();
  } else {
    h = ransac(true);
    f = ransac(false);
  }
  const double sum = h.first.score + f.first.score;
  if (!(sum > 0.0)) return std::nullopt;
  InitializationResult out;
  out.homography_ratio = h.first.score / sum;
  out.homography = out.homography_ratio > config.homography_ratio;
  TwoViewConfig rc = config.reconstruction;
  rc.sigma = config.sigma;
  const auto rec = out.homography ? reconstruct_from_homography(h.second, K, pts1, pts2, h.first.inliers, rc)
                                  : reconstruct_from_fundamental(f.second, K, pts1, pts2, f.first.inliers, rc);
  if (!rec) return std::nullopt;
  out.reconstruction = *rec;
  return out;
}

FLOWSLAM_END_NAMESPACE

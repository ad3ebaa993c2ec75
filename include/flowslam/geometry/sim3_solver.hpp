// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: ORB-SLAM3's Sim3Solver — RANSAC over 3-point Horn similarities between two keyframes' points.
#pragma once

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/umeyama.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// χ²(2 DoF) at 99 %: ORB-SLAM3 Sim3Solver's inlier gate, error² < 9.210·σ² in each keyframe (spec §8.1).
inline constexpr double kChi2Sim3Ransac = 9.210;

/// One map-point match between keyframe 1 and keyframe 2, in each keyframe's camera frame.
///
/// Convention: S12 maps camera-2 points into camera 1, p_cam1 = S12 · p_cam2.
struct Sim3Correspondence {
  Vec3d p1_cam1 = Vec3d::Zero();  ///< the map point of keyframe 1's match, in camera-1 coordinates
  Vec3d p2_cam2 = Vec3d::Zero();  ///< the map point of keyframe 2's match, in camera-2 coordinates
  Vec2d pixel1 = Vec2d::Zero();   ///< keyframe 1's keypoint (raw pixels, through the camera model)
  Vec2d pixel2 = Vec2d::Zero();   ///< keyframe 2's keypoint
  double sigma2_1 = 1.0;          ///< σ²(octave) of keypoint 1 (ORB-SLAM3 mvLevelSigma2)
  double sigma2_2 = 1.0;          ///< σ²(octave) of keypoint 2
};

/// RANSAC settings. ORB-SLAM3 v1.0 loop/merge detection uses (0.99, 15, 300) in batches of 20 iterations; ORB-SLAM2
/// (0.99, 20, 300) in batches of 5 (spec §8.1). Scale is free in monocular mode (fix_scale = false).
struct Sim3RansacConfig {
  double probability = 0.99;
  int min_inliers = 20;
  int max_iterations = 300;
  bool fix_scale = false;
  std::uint64_t seed = 0;
  /// Compare against the projection of each keyframe's own point, π1(p1_cam1) and π2(p2_cam2), instead of
  /// pixel1/pixel2. ORB-SLAM3's Sim3Solver does this (FromCameraToImage in its constructor); OptimizeSim3 uses the
  /// keypoints. Off by default: the keypoints are what was observed.
  bool use_point_projections = false;
};

/// What a RANSAC run (or one batch of it) returns.
struct Sim3RansacResult {
  std::optional<Sim3d> S12;  ///< the converged minimal model (p_cam1 = S12·p_cam2); nullopt unless converged
  std::vector<bool> inliers;  ///< one per match, set only when converged (ORB-SLAM3 vbInliers)
  int n_inliers = 0;          ///< inliers of S12 (0 unless converged)
  int iterations = 0;         ///< hypotheses drawn so far, all batches together (ORB-SLAM3 mnIterations)
  bool no_more = false;       ///< ORB-SLAM3 bNoMore: the iteration budget is spent (or too few matches)
  int best_n_inliers = 0;     ///< the most inliers any hypothesis so far had (diagnostics)
};

/// What the solver needs of a camera: the checked projection (nullopt outside the model's domain).
template <typename C>
concept Sim3SolverCamera = requires(const C& camera, const Vec3d& p_cam) {
  { camera.project_checked(p_cam) } -> std::convertible_to<std::optional<Vec2d>>;
};

/// ORB-SLAM3's Sim3Solver (Sim3Solver.cc), stateful so that it can run in batches as LoopClosing does.
///
/// Each iteration draws 3 distinct matches, fits S12 in closed form (Horn 1987 / Umeyama 1991: the same rotation and
/// ORB-SLAM3's scale s = Σ p₁'·(R p₂') / Σ‖R p₂'‖² over the centred points; umeyama_alignment computes exactly these,
/// with Eigen's SVD instead of Horn's 4×4 eigenproblem) and counts the matches with
/// ‖π1(S12·p2) − pixel1‖² < 9.210·σ²₁ and ‖π2(S12⁻¹·p1) − pixel2‖² < 9.210·σ²₂ (strict, as ORB-SLAM3). A point that
/// lands behind a camera (z ≤ 0) or outside its projection domain (project_checked) is an outlier; ORB-SLAM3
/// projects it anyway. A hypothesis with ≥ the best count so far becomes the best; the first one with **more than**
/// min_inliers inliers converges and is returned at once (ORB-SLAM3 `mnInliersi > mRansacMinInliers`; no refinement:
/// OptimizeSim3 does that). Collinear minimal sets are skipped (they still count as an iteration).
///
/// Iteration budget (SetRansacParameters): ε = min_inliers/N, n = ⌈log(1 − p)/log(1 − ε³)⌉ (1 when min_inliers = N),
/// then max(1, min(n, max_iterations)). With N < min_inliers (or N < 3) every call returns no_more at once.
///
/// Sampling: std::mt19937_64(seed) and integer arithmetic (rng() % k), as the two-view initializer, because ORB-SLAM3's
/// rand() and std::uniform_int_distribution are not portable. The RNG lives in the solver, so running the budget in
/// one call or in batches of any size draws the same hypotheses and gives the same answer.
///
/// Holds pointers to the matches and the cameras, which must outlive it.
template <Sim3SolverCamera Camera1, Sim3SolverCamera Camera2> class Sim3Solver {
 public:
  Sim3Solver(const std::vector<Sim3Correspondence>& matches, const Camera1& camera1, const Camera2& camera2,
             const Sim3RansacConfig& config)
      : matches_(&matches), camera1_(&camera1), camera2_(&camera2), config_(config), rng_(config.seed) {
    const std::size_t n = matches.size();
    pool_.resize(n);
    for (std::size_t i = 0; i < n; ++i) pool_[i] = i;
    reference1_.resize(n);
    reference2_.resize(n);
    max_error1_.resize(n);
    max_error2_.resize(n);
    valid_.assign(n, true);
    for (std::size_t i = 0; i < n; ++i) {
      const Sim3Correspondence& m = matches[i];
      max_error1_[i] = kChi2Sim3Ransac * m.sigma2_1;
      max_error2_[i] = kChi2Sim3Ransac * m.sigma2_2;
      if (config.use_point_projections) {
        const auto u1 = project_in_front(camera1, m.p1_cam1);
        const auto u2 = project_in_front(camera2, m.p2_cam2);
        valid_[i] = u1.has_value() && u2.has_value();
        reference1_[i] = u1.value_or(Vec2d::Zero());
        reference2_[i] = u2.value_or(Vec2d::Zero());
      } else {
        reference1_[i] = m.pixel1;
        reference2_[i] = m.pixel2;
      }
    }
    max_iterations_ = iteration_budget(static_cast<int>(n), config);
    best_inlier_mask_.assign(n, false);
    current_.assign(n, false);
  }
  Sim3Solver(const std::vector<Sim3Correspondence>&& matches, const Camera1& camera1, const Camera2& camera2,
             const Sim3RansacConfig& config) = delete;

  /// ORB-SLAM3's iteration budget for N matches (see the class comment).
  [[nodiscard]] static int iteration_budget(int n, const Sim3RansacConfig& config) {
    const int cap = std::max(1, config.max_iterations);
    if (n <= 0 || config.min_inliers >= n) return config.min_inliers == n ? 1 : cap;
    const double epsilon = static_cast<double>(std::max(0, config.min_inliers)) / static_cast<double>(n);
    const double ratio = std::log(1.0 - config.probability) / std::log(1.0 - epsilon * epsilon * epsilon);
    if (!(ratio < static_cast<double>(cap))) return cap;  // also NaN/inf (p ≥ 1, ε = 0)
    return std::max(1, std::min(static_cast<int>(std::ceil(ratio)), cap));
  }

  /// Up to `n` more hypotheses (ORB-SLAM3 iterate(nIterations, bNoMore, vbInliers, nInliers, bConverge)).
  Sim3RansacResult iterate(int n) {
    const std::size_t num = matches_->size();
    Sim3RansacResult result;
    result.inliers.assign(num, false);
    if (num < 3 || static_cast<int>(num) < config_.min_inliers) {
      result.no_more = true;
      result.iterations = iterations_;
      return result;
    }
    Eigen::Matrix3d p1, p2;
    for (int batch = 0; iterations_ < max_iterations_ && batch < n; ++batch) {
      ++iterations_;
      std::size_t left = num;
      for (int k = 0; k < 3; ++k) {
        // Partial Fisher–Yates over the persistent pool: uniform 3-subsets of all matches, no per-draw copy.
        const std::size_t r = static_cast<std::size_t>(rng_() % left);
        --left;
        std::swap(pool_[r], pool_[left]);
        const Sim3Correspondence& m = (*matches_)[pool_[left]];
        p1.col(k) = m.p1_cam1;
        p2.col(k) = m.p2_cam2;
      }
      const AlignmentResult fit = umeyama_alignment(p2, p1, /*with_scale=*/!config_.fix_scale);
      if (!fit) continue;
      const Sim3d& S12 = *fit.T_target_source;
      const int count = check_inliers(S12, current_);
      if (count >= best_n_inliers_) {
        best_n_inliers_ = count;
        best_inlier_mask_ = current_;
        best_S12_ = S12;
        if (count > config_.min_inliers) {
          result.S12 = S12;
          result.inliers = current_;
          result.n_inliers = count;
          result.iterations = iterations_;
          result.best_n_inliers = best_n_inliers_;
          return result;
        }
      }
    }
    result.no_more = iterations_ >= max_iterations_;
    result.iterations = iterations_;
    result.best_n_inliers = best_n_inliers_;
    return result;
  }

  /// Inlier test of any S12 against these matches (mask resized to N); returns the count.
  int check_inliers(const Sim3d& S12, std::vector<bool>& inlier) const {
    const std::size_t num = matches_->size();
    inlier.assign(num, false);
    const Sim3d S21 = S12.inverse();
    int count = 0;
    for (std::size_t i = 0; i < num; ++i) {
      if (!valid_[i]) continue;
      const Sim3Correspondence& m = (*matches_)[i];
      const auto u1 = project_in_front(*camera1_, S12 * m.p2_cam2);
      if (!u1 || !((*u1 - reference1_[i]).squaredNorm() < max_error1_[i])) continue;
      const auto u2 = project_in_front(*camera2_, S21 * m.p1_cam1);
      if (!u2 || !((*u2 - reference2_[i]).squaredNorm() < max_error2_[i])) continue;
      inlier[i] = true;
      ++count;
    }
    return count;
  }

  [[nodiscard]] int iterations() const { return iterations_; }
  [[nodiscard]] int max_iterations() const { return max_iterations_; }
  [[nodiscard]] int best_n_inliers() const { return best_n_inliers_; }
  /// The best hypothesis so far (ORB-SLAM3 GetEstimatedTransformation), converged or not.
  [[nodiscard]] const std::optional<Sim3d>& best_S12() const { return best_S12_; }
  [[nodiscard]] const std::vector<bool>& best_inliers() const { return best_inlier_mask_; }

 private:
  template <typename Camera> static std::optional<Vec2d> project_in_front(const Camera& camera, const Vec3d& p) {
    if (!(p.z() > 0.0)) return std::nullopt;
    return camera.project_checked(p);
  }

  const std::vector<Sim3Correspondence>* matches_;
  const Camera1* camera1_;
  const Camera2* camera2_;
  Sim3RansacConfig config_;
  std::mt19937_64 rng_;
  std::vector<std::size_t> pool_;
  std::vector<Vec2d> reference1_, reference2_;
  std::vector<double> max_error1_, max_error2_;
  std::vector<bool> valid_;
  std::vector<bool> current_;
  std::vector<bool> best_inlier_mask_;
  std::optional<Sim3d> best_S12_;
  int best_n_inliers_ = 0;
  int iterations_ = 0;
  int max_iterations_ = 1;
};

/// Runs Sim3Solver to the end of its budget or to convergence, whichever comes first (ORB-SLAM3's
/// `while (!bConverge && !bNoMore) iterate(...)`; the batch size does not change the answer).
template <Sim3SolverCamera Camera1, Sim3SolverCamera Camera2>
Sim3RansacResult sim3_ransac(const std::vector<Sim3Correspondence>& matches, const Camera1& camera1,
                             const Camera2& camera2, const Sim3RansacConfig& config) {
  Sim3Solver<Camera1, Camera2> solver(matches, camera1, camera2, config);
  return solver.iterate(solver.max_iterations());
}

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend: the optimization problems a backend solves, as plain data (no map, no frontend types).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// χ²(2 DoF) at 95 %: ORB-SLAM3's outlier gate for monocular reprojection residuals (spec §6.6, §9).
inline constexpr double kChi2Mono = 5.991;

/// One reprojection measurement. The residual is r = π(T_cam_world · p_world) − pixel (raw pixels through
/// the camera model) and its cost is rᵀ diag(information) r: `information` is what the WeightingPolicy gave
/// the match (ORB-SLAM3: 1/σ²(octave) on both axes; OF: 1; OF-U: the per-axis confidence). The χ² outlier test
/// weighs the residual with diag(information ⊙ gate_factor): 1 is g2o's chi2 (ORB-SLAM3), and
/// LearnedConfidenceWeighting's 1/c keeps OF-U's gate in OF's pixels (WeightingPolicy::gate_information).
struct ReprojectionObservation {
  int pose = 0;   ///< index into the problem's poses
  int point = 0;  ///< index into the problem's points
  Vec2d pixel = Vec2d::Zero();
  Vec2d information = Vec2d::Ones();
  Vec2d gate_factor = Vec2d::Ones();
};

/// Motion-only BA (ORB-SLAM3 `Optimizer::PoseOptimization`): one free pose, fixed points.
struct PoseProblem {
  SE3d T_cam_world;                ///< in: the initial pose; out: the optimized pose (untouched when < 3 matches)
  std::vector<Vec3d> points_world;  ///< one per match
  std::vector<Vec2d> pixels;        ///< raw keypoint pixels, one per match
  std::vector<Vec2d> information;   ///< diagonal information, one per match
  std::vector<Vec2d> gate_factor;   ///< the χ² test's factor on it, one per match (ReprojectionObservation)
  std::vector<bool> outlier;        ///< out: chi² > gate after the last round (resized by the solver)

  [[nodiscard]] std::size_t size() const noexcept { return points_world.size(); }
  void add(const Vec3d& p_world, const Vec2d& pixel, const Vec2d& info, const Vec2d& gate = Vec2d::Ones()) {
    points_world.push_back(p_world);
    pixels.push_back(pixel);
    information.push_back(info);
    gate_factor.push_back(gate);
  }
};

/// Motion-only BA schedule (spec §6.6): 4 rounds × 10 LM iterations, each round restarting from the initial
/// pose (the ORB-SLAM2/3 quirk), χ² re-classification of every edge after each round, Huber δ = √5.991 on the
/// whitened error in the first 3 rounds, early stop when the problem has fewer than 10 edges (all of them, outliers
/// included, as ORB-SLAM3's optimizer.edges().size() < 10).
struct PoseOptimizationConfig {
  int rounds = 4;
  int iterations_per_round = 10;
  int robust_rounds = 3;  ///< rounds 1..robust_rounds use Huber; later rounds plain least squares
  double chi2 = kChi2Mono;
  double huber_delta = std::sqrt(kChi2Mono);
  int min_edges = 10;  ///< fewer matches than this: one round only
  bool reset_each_round = true;  ///< ORB-SLAM3 restarts each round from the initial pose
};

/// Bundle adjustment over poses and points (initial global BA, local BA, loop global BA).
struct BundleProblem {
  std::vector<SE3d> T_cam_world;       ///< in/out
  std::vector<bool> pose_fixed;        ///< same size as T_cam_world
  std::vector<Vec3d> points_world;     ///< in/out (all free)
  std::vector<ReprojectionObservation> observations;

  int add_pose(const SE3d& T, bool fixed) {
    T_cam_world.push_back(T);
    pose_fixed.push_back(fixed);
    return static_cast<int>(T_cam_world.size()) - 1;
  }
  int add_point(const Vec3d& p) {
    points_world.push_back(p);
    return static_cast<int>(points_world.size()) - 1;
  }
};

/// Bundle adjustment settings: initial GBA 20 iterations (Huber √5.99), local BA 10 (Huber √5.991), loop GBA 10
/// without Huber (spec §9).
struct BundleConfig {
  int iterations = 10;
  bool robust = true;
  double huber_delta = std::sqrt(kChi2Mono);
  double chi2 = kChi2Mono;  ///< the gate BundleResult::outlier reports against
};

/// What a bundle adjustment reports per observation, evaluated at the returned estimate.
struct BundleResult {
  std::vector<double> chi2;        ///< rᵀ diag(information ⊙ gate_factor) r per observation
  std::vector<bool> outlier;       ///< chi2 > config.chi2 or the point is behind the camera (depth ≤ 0)
  int iterations = 0;              ///< LM iterations run
  bool aborted = false;            ///< stopped early by the abort flag
};

FLOWSLAM_END_NAMESPACE

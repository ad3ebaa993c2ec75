// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend/ceres: ORB-SLAM3's motion-only BA and (local/global) bundle adjustment in Ceres 2.1.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <deque>
#include <memory>
#include <vector>

#include <ceres/iteration_callback.h>
#include <ceres/loss_function.h>
#include <ceres/ordered_groups.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include "flowslam/backend/ceres/reprojection_cost.hpp"
#include "flowslam/backend/ceres/se3_manifold.hpp"
#include "flowslam/backend/problem.hpp"
#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// Problem options for blocks, losses and manifolds that the caller owns (stack or deque): nothing is deleted.
inline ceres::Problem::Options borrowed_problem_options() {
  ceres::Problem::Options options;
  options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  return options;
}

/// Quiet, single-threaded Levenberg–Marquardt (deterministic: same input, bit-identical output).
inline ceres::Solver::Options lm_options(int iterations, ceres::LinearSolverType linear_solver) {
  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  options.linear_solver_type = linear_solver;
  options.max_num_iterations = iterations;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  return options;
}

/// ORB-SLAM3 abortBA: stops the minimizer (keeping its current estimate) once the flag reads true.
class AbortCallback final : public ceres::IterationCallback {
 public:
  explicit AbortCallback(const std::atomic<bool>* abort) : abort_(abort) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& /*summary*/) override {
    if (abort_ != nullptr && abort_->load(std::memory_order_relaxed)) {
      fired_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  [[nodiscard]] bool fired() const { return fired_; }

 private:
  const std::atomic<bool>* abort_;
  bool fired_ = false;
};

}  // namespace detail

/// The ORB-SLAM3 optimizations (spec §6.6 and §9) on Ceres: motion-only BA and bundle adjustment with analytic
/// reprojection Jacobians, the SE3Manifold (right perturbation) and ceres::HuberLoss for the robust stages.
///
/// Single-threaded and deterministic. Stateless apart from the configuration, so one instance may be shared
/// by threads that call it concurrently.
class CeresBackend {
 public:
  struct Config {
    PoseOptimizationConfig pose{};
  };

  CeresBackend() = default;
  explicit CeresBackend(const Config& config) : config_(config) {}

  [[nodiscard]] const Config& config() const { return config_; }

  /// ORB-SLAM3 PoseOptimization (spec §6.6) as PoseOptimizationConfig documents: `rounds` rounds of
  /// `iterations_per_round` LM iterations (dense normal equations, 6 unknowns); each round starts from the
  /// initial pose (reset_each_round) and holds only the current inliers, with HuberLoss(huber_delta) in the first
  /// robust_rounds rounds; after each round every match (earlier outliers included) is re-classified by
  /// χ² > chi2; with fewer than min_edges matches in all the schedule stops after the first round. The pose of the last round is
  /// written back.
  ///
  /// @return N − outliers; 0 (pose untouched, every match flagged an outlier) when N < 3.
  /// problem.outlier is resized to N and holds the final classification.
  template <ReprojectionCamera Camera> int optimize_pose(const Camera& camera, PoseProblem& problem) const;

  /// Levenberg–Marquardt bundle adjustment over the poses with pose_fixed false and every observed point
  /// (unobserved points and poses are untouched): config.iterations iterations, HuberLoss(config.huber_delta)
  /// when config.robust, SPARSE_SCHUR with the points eliminated first. `abort` (may be null) is polled after
  /// each iteration (ORB-SLAM3 abortBA; already true: nothing moves). A problem without observations returns
  /// at once (iterations 0).
  ///
  /// @return χ² per observation at the returned estimate, outlier = χ² > config.chi2 or depth ≤ 0, the LM
  /// iterations run and whether the abort flag stopped them.
  template <ReprojectionCamera Camera>
  BundleResult bundle_adjust(const Camera& camera, BundleProblem& problem, const BundleConfig& config,
                             const std::atomic<bool>* abort = nullptr) const;

 private:
  Config config_{};
};

// ---- implementation -------------------------------------------------------------------------------------------

template <ReprojectionCamera Camera>
int CeresBackend::optimize_pose(const Camera& camera, PoseProblem& problem) const {
  const PoseOptimizationConfig& cfg = config_.pose;
  const std::size_t n = problem.size();
  FLOWSLAM_ASSERT(problem.pixels.size() == n && problem.information.size() == n,
                  "PoseProblem: points_world, pixels and information must have the same size");
  FLOWSLAM_ASSERT(problem.gate_factor.empty() || problem.gate_factor.size() == n,
                  "PoseProblem: gate_factor must be empty or one per match");
  problem.outlier.assign(n, false);
  if (n < 3) {
    // ORB-SLAM3 returns 0 without touching the frame; every match counts as unusable.
    problem.outlier.assign(n, true);
    return 0;
  }

  // The costs are built once and borrowed by each round's problem (a deque: CostFunction is not movable).
  std::deque<PoseReprojectionCost<Camera>> costs;
  for (std::size_t i = 0; i < n; ++i)
    costs.emplace_back(camera, problem.points_world[i], problem.pixels[i], problem.information[i],
                       problem.gate_factor.empty() ? Vec2d::Ones() : problem.gate_factor[i]);

  double initial[SE3d::kNumParams];
  problem.T_cam_world.to_params(initial);
  double pose[SE3d::kNumParams];
  std::copy(initial, initial + SE3d::kNumParams, pose);

  SE3Manifold manifold;
  ceres::HuberLoss huber(cfg.huber_delta);
  const ceres::Solver::Options options =
      detail::lm_options(cfg.iterations_per_round, ceres::DENSE_NORMAL_CHOLESKY);
  const ceres::Problem::Options problem_options = detail::borrowed_problem_options();

  std::vector<bool> outlier(n, false);
  std::size_t bad = 0;
  bool optimized = false;
  for (int round = 0; round < cfg.rounds; ++round) {
    if (bad == n) break;  // nothing left to optimise (only reachable with min_edges ≤ 0)
    if (cfg.reset_each_round) std::copy(initial, initial + SE3d::kNumParams, pose);
    // Only the current inliers (ORB-SLAM3: initializeOptimization(0) over the level-0 edges).
    ceres::Problem ceres_problem(problem_options);
    ceres_problem.AddParameterBlock(pose, SE3d::kNumParams, &manifold);
    ceres::LossFunction* loss = round < cfg.robust_rounds ? &huber : nullptr;
    for (std::size_t i = 0; i < n; ++i)
      if (!outlier[i]) ceres_problem.AddResidualBlock(&costs[i], loss, pose);
    ceres::Solver::Summary summary;
    ceres::Solve(options, &ceres_problem, &summary);
    optimized = true;

    // Re-classify every match, earlier outliers included, at this round's estimate.
    bad = 0;
    for (std::size_t i = 0; i < n; ++i) {
      outlier[i] = costs[i].chi2(pose) > cfg.chi2;
      if (outlier[i]) ++bad;
    }
    // ORB-SLAM3 stops when the graph has fewer than 10 edges — all edges, outliers included (optimizer.edges()), so a
    // poor first round (few inliers) still gets the later rounds, each restarting from the initial pose.
    if (static_cast<int>(n) < cfg.min_edges) break;
  }
  if (!optimized) {
    // No round ran (rounds ≤ 0): classify at the initial pose and leave it untouched.
    bad = 0;
    for (std::size_t i = 0; i < n; ++i) {
      outlier[i] = costs[i].chi2(initial) > cfg.chi2;
      if (outlier[i]) ++bad;
    }
  } else {
    problem.T_cam_world = SE3d::from_params(pose);
  }
  problem.outlier = outlier;
  return static_cast<int>(n - bad);
}

template <ReprojectionCamera Camera>
BundleResult CeresBackend::bundle_adjust(const Camera& camera, BundleProblem& problem, const BundleConfig& config,
                                         const std::atomic<bool>* abort) const {
  const std::size_t num_poses = problem.T_cam_world.size();
  const std::size_t num_points = problem.points_world.size();
  const std::size_t num_obs = problem.observations.size();
  FLOWSLAM_ASSERT(problem.pose_fixed.size() == num_poses, "BundleProblem: pose_fixed must match T_cam_world");
  for (const ReprojectionObservation& obs : problem.observations)
    FLOWSLAM_ASSERT(obs.pose >= 0 && static_cast<std::size_t>(obs.pose) < num_poses && obs.point >= 0 &&
                        static_cast<std::size_t>(obs.point) < num_points,
                    "BundleProblem: observation index out of range");

  BundleResult result;
  if (num_obs > 0) {
    std::vector<double> pose_params(num_poses * SE3d::kNumParams);
    for (std::size_t i = 0; i < num_poses; ++i)
      problem.T_cam_world[i].to_params(pose_params.data() + i * SE3d::kNumParams);

    SE3Manifold manifold;
    ceres::HuberLoss huber(config.huber_delta);
    ceres::LossFunction* loss = config.robust ? &huber : nullptr;
    ceres::Problem ceres_problem(detail::borrowed_problem_options());
    std::deque<ReprojectionCost<Camera>> costs;
    std::vector<bool> pose_used(num_poses, false);
    std::vector<bool> point_used(num_points, false);
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    for (const ReprojectionObservation& obs : problem.observations) {
      double* pose = pose_params.data() + static_cast<std::size_t>(obs.pose) * SE3d::kNumParams;
      double* point = problem.points_world[static_cast<std::size_t>(obs.point)].data();
      if (!pose_used[static_cast<std::size_t>(obs.pose)]) {
        pose_used[static_cast<std::size_t>(obs.pose)] = true;
        ceres_problem.AddParameterBlock(pose, SE3d::kNumParams, &manifold);
        if (problem.pose_fixed[static_cast<std::size_t>(obs.pose)]) ceres_problem.SetParameterBlockConstant(pose);
        ordering->AddElementToGroup(pose, 1);
      }
      if (!point_used[static_cast<std::size_t>(obs.point)]) {
        point_used[static_cast<std::size_t>(obs.point)] = true;
        ceres_problem.AddParameterBlock(point, 3);
        ordering->AddElementToGroup(point, 0);
      }
      costs.emplace_back(camera, obs.pixel, obs.information, obs.gate_factor);
      ceres_problem.AddResidualBlock(&costs.back(), loss, pose, point);
    }

    ceres::Solver::Options options = detail::lm_options(config.iterations, ceres::SPARSE_SCHUR);
    options.linear_solver_ordering = ordering;
    detail::AbortCallback callback(abort);
    options.callbacks.push_back(&callback);
    ceres::Solver::Summary summary;
    ceres::Solve(options, &ceres_problem, &summary);
    // summary.iterations starts with iteration 0 (the initial evaluation), which Ceres also counts as a
    // successful step.
    result.iterations = summary.iterations.empty() ? 0 : static_cast<int>(summary.iterations.size()) - 1;
    result.aborted = callback.fired();

    for (std::size_t i = 0; i < num_poses; ++i)
      if (pose_used[i] && !problem.pose_fixed[i])
        problem.T_cam_world[i] = SE3d::from_params(pose_params.data() + i * SE3d::kNumParams);
  }

  result.chi2.resize(num_obs);
  result.outlier.resize(num_obs);
  for (std::size_t k = 0; k < num_obs; ++k) {
    const ReprojectionObservation& obs = problem.observations[k];
    const SE3d& T = problem.T_cam_world[static_cast<std::size_t>(obs.pose)];
    const Vec3d& p_world = problem.points_world[static_cast<std::size_t>(obs.point)];
    double params[SE3d::kNumParams];
    T.to_params(params);
    Vec2d r;
    detail::evaluate_reprojection(camera, params, p_world, obs.pixel, detail::sqrt_information(obs.information),
                                  r.data(), nullptr, nullptr);
    result.chi2[k] = detail::gated_chi2(r, obs.gate_factor);
    const double depth = (T * p_world).z();
    result.outlier[k] = result.chi2[k] > config.chi2 || !(depth > 0.0);
  }
  return result;
}

FLOWSLAM_END_NAMESPACE

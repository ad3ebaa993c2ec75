// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend/ceres: ORB-SLAM3's essential-graph optimization — a Sim(3) pose graph solved with Ceres.
#pragma once

#include <cmath>
#include <cstddef>
#include <deque>
#include <vector>

#include <Eigen/Core>
#include <ceres/problem.h>
#include <ceres/sized_cost_function.h>
#include <ceres/solver.h>

#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/backend/ceres/sim3_manifold.hpp"
#include "flowslam/backend/pose_graph.hpp"
#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// Residual r = √w · Log(S_i_j⁻¹ · S_i_w · S_j_w⁻¹) of a Sim3 edge and, when the pointers are non-null, its row-major
/// 7×8 Jacobians with respect to the raw blocks of S_i_w and S_j_w.
///
/// With E = S_j_i · S_i_w · S_j_w⁻¹ and right perturbations: S_i_w·Exp(δ) gives E·Exp(Ad(S_j_w)·δ) and S_j_w·Exp(δ)
/// gives E·Exp(−Ad(S_j_w)·δ), so J_r_δi = √w · Jr⁻¹(r)·Ad(S_j_w) = −J_r_δj (Solà 2018 eqs. 41, 62–64 with
/// Sim3::adjoint and Sim3::right_jacobian_inverse); then × d Log(S⁻¹·from_params(x))/dx for the raw blocks.
inline void evaluate_sim3_edge(const Sim3d& S_j_i, double sqrt_weight, const double* params_i,
                               const double* params_j, double* residuals, double* J_r_params_i,
                               double* J_r_params_j) {
  const Sim3d S_i_w = Sim3d::from_params(params_i);
  const Sim3d S_j_w = Sim3d::from_params(params_j);
  const Vec7<double> tau = (S_j_i * S_i_w * S_j_w.inverse()).log();
  Eigen::Map<Vec7<double>> r(residuals);
  r = sqrt_weight * tau;
  if (J_r_params_i == nullptr && J_r_params_j == nullptr) return;
  const Mat7<double> J_r_delta_i = sqrt_weight * (Sim3d::right_jacobian_inverse(tau) * S_j_w.adjoint());
  using RowMajor78 = Eigen::Matrix<double, 7, 8, Eigen::RowMajor>;
  if (J_r_params_i != nullptr) {
    Eigen::Map<RowMajor78> J_i(J_r_params_i);
    J_i = J_r_delta_i * sim3_J_tangent_raw_params(params_i);
  }
  if (J_r_params_j != nullptr) {
    Eigen::Map<RowMajor78> J_j(J_r_params_j);
    J_j = -J_r_delta_i * sim3_J_tangent_raw_params(params_j);
  }
}

}  // namespace detail

/// One Sim3PoseGraph edge as a Ceres cost: blocks S_i_w and S_j_w ([qx qy qz qw tx ty tz s], Sim3Manifold), residual
/// √weight · Log(S_i_j⁻¹ · S_i_w · S_j_w⁻¹) (ORB-SLAM3 EdgeSim3). Analytic Jacobians.
class Sim3EdgeCost final : public ceres::SizedCostFunction<7, 8, 8> {
 public:
  Sim3EdgeCost(const Sim3d& S_i_j, double weight)
      : S_j_i_(S_i_j.inverse()), sqrt_weight_(std::sqrt(weight > 0.0 ? weight : 0.0)) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    detail::evaluate_sim3_edge(S_j_i_, sqrt_weight_, parameters[0], parameters[1], residuals,
                               jacobians == nullptr ? nullptr : jacobians[0],
                               jacobians == nullptr ? nullptr : jacobians[1]);
    return true;
  }

  /// weight·‖Log(S_i_j⁻¹ · S_i_w · S_j_w⁻¹)‖².
  [[nodiscard]] double chi2(const Sim3d& S_i_w, const Sim3d& S_j_w) const {
    return sqrt_weight_ * sqrt_weight_ * (S_j_i_ * S_i_w * S_j_w.inverse()).log().squaredNorm();
  }

 private:
  Sim3d S_j_i_;
  double sqrt_weight_;
};

/// Σ weight·‖r‖² over the graph's edges at its current vertices.
inline double pose_graph_chi2(const Sim3PoseGraph& graph) {
  double cost = 0.0;
  for (const Sim3PoseGraph::Edge& e : graph.edges) {
    const Sim3d& S_i_w = graph.S_cam_world[static_cast<std::size_t>(e.i)];
    const Sim3d& S_j_w = graph.S_cam_world[static_cast<std::size_t>(e.j)];
    cost += e.weight * (e.S_i_j.inverse() * S_i_w * S_j_w.inverse()).log().squaredNorm();
  }
  return cost;
}

/// ORB-SLAM3 Optimizer::OptimizeEssentialGraph (mono: Sim3, 7 DoF; fix_scale: 6 DoF) on Ceres: Levenberg–Marquardt
/// for config.iterations iterations, initial trust-region radius 1e16 (g2o's λ₀ = 1e-16, the first step is
/// Gauss–Newton), no robust kernel, sparse normal Cholesky, one thread (deterministic). Vertices without edges and
/// fixed vertices are untouched.
///
/// What the vertices start at is the caller's: ORB-SLAM3 starts the loop keyframes at their corrected Sim3 and the
/// others at their SE3 pose (scale 1), and afterwards moves each point with its reference keyframe.
inline PoseGraphResult optimize_pose_graph(Sim3PoseGraph& graph, const PoseGraphConfig& config) {
  const std::size_t num_vertices = graph.S_cam_world.size();
  FLOWSLAM_ASSERT(graph.fixed.size() == num_vertices, "Sim3PoseGraph: fixed must match S_cam_world");
  for (const Sim3PoseGraph::Edge& e : graph.edges)
    FLOWSLAM_ASSERT(e.i >= 0 && e.j >= 0 && static_cast<std::size_t>(e.i) < num_vertices &&
                        static_cast<std::size_t>(e.j) < num_vertices && e.i != e.j,
                    "Sim3PoseGraph: edge vertex index out of range or i == j");

  PoseGraphResult result;
  result.initial_cost = pose_graph_chi2(graph);
  result.final_cost = result.initial_cost;
  if (graph.edges.empty() || config.iterations <= 0) return result;

  std::vector<double> params(num_vertices * Sim3d::kNumParams);
  for (std::size_t v = 0; v < num_vertices; ++v) graph.S_cam_world[v].to_params(params.data() + v * Sim3d::kNumParams);

  Sim3Manifold manifold(config.fix_scale);
  ceres::Problem problem(detail::borrowed_problem_options());
  std::deque<Sim3EdgeCost> costs;
  std::vector<bool> used(num_vertices, false);
  bool any_free = false;
  for (const Sim3PoseGraph::Edge& e : graph.edges) {
    for (const int v : {e.i, e.j}) {
      const std::size_t vi = static_cast<std::size_t>(v);
      if (used[vi]) continue;
      used[vi] = true;
      double* block = params.data() + vi * Sim3d::kNumParams;
      problem.AddParameterBlock(block, Sim3d::kNumParams, &manifold);
      if (graph.fixed[vi]) {
        problem.SetParameterBlockConstant(block);
      } else {
        any_free = true;
      }
    }
    costs.emplace_back(e.S_i_j, e.weight);
    problem.AddResidualBlock(&costs.back(), nullptr, params.data() + static_cast<std::size_t>(e.i) * Sim3d::kNumParams,
                             params.data() + static_cast<std::size_t>(e.j) * Sim3d::kNumParams);
  }
  if (!any_free) return result;

  ceres::Solver::Options options = detail::lm_options(config.iterations, ceres::SPARSE_NORMAL_CHOLESKY);
  options.initial_trust_region_radius = 1e16;
  options.max_trust_region_radius = 1e32;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  // summary.iterations starts with iteration 0 (the initial evaluation).
  result.iterations = summary.iterations.empty() ? 0 : static_cast<int>(summary.iterations.size()) - 1;

  for (std::size_t v = 0; v < num_vertices; ++v)
    if (used[v] && !graph.fixed[v]) graph.S_cam_world[v] = Sim3d::from_params(params.data() + v * Sim3d::kNumParams);
  result.final_cost = pose_graph_chi2(graph);
  return result;
}

FLOWSLAM_END_NAMESPACE

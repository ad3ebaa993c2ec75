// SPDX-License-Identifier: BSD-3-Clause
// flowslam/backend: the Sim(3) pose graph of ORB-SLAM3's essential-graph optimization, as plain data (no Ceres).
#pragma once

#include <cstddef>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A pose graph in Sim(3) (ORB-SLAM3 Optimizer::OptimizeEssentialGraph, monocular, spec §8.2 step 6 and §9): one
/// vertex S_cam_world per keyframe, relative-Sim3 edges.
///
/// Edge (i, j) measures S_i_j = S_i_w · S_j_w⁻¹ (maps camera-j points into camera i) with information weight·I₇;
/// its residual is r = Log(S_i_j⁻¹ · S_i_w · S_j_w⁻¹), zero when the vertices agree with the measurement (ORB-SLAM3
/// EdgeSim3: Log(S_ji · S_iw · S_jw⁻¹) with S_ji = S_i_j⁻¹). ORB-SLAM3 uses Ω = I₇ for every edge (weight 1).
struct Sim3PoseGraph {
  std::vector<Sim3d> S_cam_world;  ///< in/out, one vertex per keyframe
  std::vector<bool> fixed;         ///< same size; fixed vertices never move (ORB-SLAM3: the map's first keyframe)
  struct Edge {
    int i = 0;
    int j = 0;
    Sim3d S_i_j;          ///< measurement S_i_w · S_j_w⁻¹
    double weight = 1.0;  ///< information weight·I₇
  };
  std::vector<Edge> edges;

  int add_vertex(const Sim3d& S, bool is_fixed) {
    S_cam_world.push_back(S);
    fixed.push_back(is_fixed);
    return static_cast<int>(S_cam_world.size()) - 1;
  }
  void add_edge(int i, int j, const Sim3d& S_i_j, double weight = 1.0) {
    FLOWSLAM_ASSERT(i >= 0 && j >= 0 && i < static_cast<int>(S_cam_world.size()) &&
                        j < static_cast<int>(S_cam_world.size()) && i != j,
                    "Sim3PoseGraph::add_edge: vertex index out of range or i == j");
    edges.push_back(Edge{i, j, S_i_j, weight});
  }
  /// The measurement the current vertices would give (S_i_w · S_j_w⁻¹), e.g. to build edges from the graph itself.
  [[nodiscard]] Sim3d relative(int i, int j) const {
    return S_cam_world[static_cast<std::size_t>(i)] * S_cam_world[static_cast<std::size_t>(j)].inverse();
  }
};

/// Essential-graph schedule: ORB-SLAM3 runs 20 LM iterations (λ₀ = 1e-16) with no robust kernel; scale free in
/// monocular mode (fix_scale = false; true gives the 6-DoF graph ORB-SLAM3 uses for stereo/RGB-D/IMU maps).
struct PoseGraphConfig {
  int iterations = 20;
  bool fix_scale = false;
};

/// What optimize_pose_graph reports. Costs are χ² = Σ weight·‖r‖² over all edges (g2o's chi2; Ceres' cost ×2).
struct PoseGraphResult {
  int iterations = 0;
  double initial_cost = 0;
  double final_cost = 0;
};

FLOWSLAM_END_NAMESPACE

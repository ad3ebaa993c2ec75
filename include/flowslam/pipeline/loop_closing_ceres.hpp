// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: loop closing's Sim(3) problems on the Ceres backend (OptimizeSim3, the essential graph) — the
// LoopClosingSolver<CeresBackend> that pipeline/loop_closing.hpp asks for; presets.hpp includes it.
#pragma once

#include <vector>

#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/backend/ceres/pose_graph.hpp"
#include "flowslam/backend/ceres/sim3_alignment.hpp"
#include "flowslam/backend/pose_graph.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/sim3_solver.hpp"
#include "flowslam/pipeline/loop_closing.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// CeresBackend's loop-closing solvers: the free functions optimize_sim3 (ORB-SLAM3 OptimizeSim3: 5 iterations, drop
/// χ² > chi2, then more) and optimize_pose_graph (ORB-SLAM3 OptimizeEssentialGraph in Sim(3)).
template <>
struct LoopClosingSolver<CeresBackend> {
  template <class Camera>
  static int optimize_sim3(const CeresBackend& /*backend*/, const std::vector<Sim3Correspondence>& matches, Sim3d& S12,
                           const Camera& camera, double chi2, bool fix_scale, std::vector<bool>& inliers) {
    Sim3AlignmentConfig config;
    config.chi2 = chi2;
    config.fix_scale = fix_scale;
    Sim3AlignmentResult result = flowslam::optimize_sim3(matches, S12, camera, camera, config);
    inliers = std::move(result.inliers);
    return result.n_inliers;
  }
  static void optimize_pose_graph(const CeresBackend& /*backend*/, Sim3PoseGraph& graph, int iterations,
                                  bool fix_scale) {
    PoseGraphConfig config;
    config.iterations = iterations;
    config.fix_scale = fix_scale;
    flowslam::optimize_pose_graph(graph, config);
  }
};

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: the named pipelines — `OrbSlam3` (ORB-SLAM3 v1.0 monocular), `OrbSlam3OF` and `OrbSlam3OFU`
// (Cioffi & Scaramuzza's learned association, uniform / learned-confidence weighting).
#pragma once

#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/flow/dis_flow.hpp"
#include "flowslam/flow/flow_gru.hpp"
#include "flowslam/frontend/flow_association.hpp"
#include "flowslam/frontend/orb_matching.hpp"
#include "flowslam/pipeline/config.hpp"
#include "flowslam/pipeline/loop_closing_ceres.hpp"
#include "flowslam/pipeline/slam.hpp"
#include "flowslam/pipeline/weighting.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3 v1.0 monocular: ORB descriptor association, information 1/σ²(octave), Ceres optimization.
using OrbSlam3 = Slam<OrbMatching, PyramidLevelWeighting, CeresBackend>;

/// ORB-SLAM3-OF with any flow estimator: flow association (FlowAssociation<Net>), every residual weight 1.
template <FlowEstimator Net>
using OrbSlam3OFWith = Slam<FlowAssociation<Net>, UniformWeighting, CeresBackend>;
/// ORB-SLAM3-OF-U with any flow estimator: flow association, the flow confidence as the residual information.
template <FlowEstimator Net>
using OrbSlam3OFUWith = Slam<FlowAssociation<Net>, LearnedConfidenceWeighting, CeresBackend>;

/// ORB-SLAM3-OF (Cioffi & Scaramuzza §III) with the paper's learned flow network (FlowGRUNet).
using OrbSlam3OF = OrbSlam3OFWith<FlowGRUNet>;
/// ORB-SLAM3-OF-U (Cioffi & Scaramuzza §III) with the paper's learned flow network (FlowGRUNet).
using OrbSlam3OFU = OrbSlam3OFUWith<FlowGRUNet>;

/// The SlamConfig of the flow variants: ORB-SLAM3's defaults except frame-to-frame / frame-to-keyframe tracking,
/// which fails below 7 inliers after motion-only BA (paper §III; spec §12). Every other threshold (the 20 / 15
/// matches asked before that BA, TrackLocalMap's 30 inliers) stays ORB-SLAM3's: the paper does not change them.
[[nodiscard]] inline SlamConfig flow_variant_config(SlamConfig config = {}) {
  config.thresholds.frame_min_inliers = 7;
  return config;
}

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: the named pipelines — `OrbSlam3` (ORB-SLAM3 v1.0 monocular).
#pragma once

#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/frontend/orb_matching.hpp"
#include "flowslam/pipeline/slam.hpp"
#include "flowslam/pipeline/weighting.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3 v1.0 monocular: ORB descriptor association, information 1/σ²(octave), Ceres optimization.
using OrbSlam3 = Slam<OrbMatching, PyramidLevelWeighting, CeresBackend>;

FLOWSLAM_END_NAMESPACE

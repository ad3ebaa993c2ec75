// SPDX-License-Identifier: BSD-3-Clause
// flowslam: the umbrella header — every public module. Needs Eigen, OpenCV and Ceres on the include path
// (target flowslam::flowslam); include the module headers instead to depend on less.
#pragma once

#include "flowslam/version.hpp"

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"

#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/concepts.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/lie_concepts.hpp"
#include "flowslam/geometry/pnp.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/so3.hpp"
#include "flowslam/geometry/triangulation.hpp"
#include "flowslam/geometry/two_view.hpp"
#include "flowslam/geometry/umeyama.hpp"

#include "flowslam/io/camera_factory.hpp"
#include "flowslam/io/dataset/open_dataset.hpp"
#include "flowslam/io/settings.hpp"
#include "flowslam/io/trajectory.hpp"

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/eval/tartanair_kitti.hpp"

#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/features/vocabulary.hpp"

#include "flowslam/nn/nn.hpp"
#include "flowslam/flow/dis_flow.hpp"
#include "flowslam/flow/flow_estimator.hpp"
#include "flowslam/flow/flow_gru.hpp"

#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/frontend/orb_matching.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/pipeline/presets.hpp"
#include "flowslam/pipeline/runner.hpp"

#include "flowslam/sim/sim.hpp"

#include "flowslam/viz/trajectory_plot.hpp"

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: the synthetic sequence generator (umbrella header).
#pragma once

#include "flowslam/sim/flow_stats.hpp"
#include "flowslam/sim/ground_truth.hpp"
#include "flowslam/sim/motion.hpp"
#include "flowslam/sim/npy.hpp"
#include "flowslam/sim/oracle_flow.hpp"
#include "flowslam/sim/path.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/sim/renderer.hpp"
#include "flowslam/sim/scene.hpp"
#include "flowslam/sim/scenes.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"
#include "flowslam/sim/texture.hpp"
#include "flowslam/sim/training_pairs.hpp"
#include "flowslam/sim/writer.hpp"

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: residual weightings — ORB-SLAM3's pyramid-level information.
#pragma once

#include "flowslam/core/types.hpp"
#include "flowslam/map/frame_data.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3's weighting: information I₂/σ²(octave) with σ = 1.2^octave (spec §6.6); every match may triangulate.
struct PyramidLevelWeighting {
  static constexpr bool kNeedsLearnedAssociation = false;
  [[nodiscard]] Vec2d information(int octave, const Vec2f& /*confidence*/, const ScaleLevels& levels) const {
    const double w = 1.0 / levels.sig2(octave);
    return Vec2d(w, w);
  }
  [[nodiscard]] bool may_triangulate(const Vec2f& /*confidence*/) const { return true; }
};

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: residual weightings — ORB-SLAM3's pyramid-level information, the flow variants' uniform and
// learned-confidence information.
#pragma once

#include <algorithm>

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
  [[nodiscard]] Vec2d gate_information(int octave, const Vec2f& confidence, const ScaleLevels& levels) const {
    return information(octave, confidence, levels);
  }
  [[nodiscard]] bool may_triangulate(const Vec2f& /*confidence*/) const { return true; }
};

/// ORB-SLAM3-OF's weighting (Cioffi & Scaramuzza §III): every reprojection residual has information 1 (with the
/// flow frontend every octave is 0, so this equals PyramidLevelWeighting there); every match may triangulate.
struct UniformWeighting {
  static constexpr bool kNeedsLearnedAssociation = false;
  [[nodiscard]] Vec2d information(int /*octave*/, const Vec2f& /*confidence*/, const ScaleLevels& /*levels*/) const {
    return Vec2d(1.0, 1.0);
  }
  [[nodiscard]] Vec2d gate_information(int octave, const Vec2f& confidence, const ScaleLevels& levels) const {
    return information(octave, confidence, levels);
  }
  [[nodiscard]] bool may_triangulate(const Vec2f& /*confidence*/) const { return true; }
};

/// ORB-SLAM3-OF-U's weighting (Cioffi & Scaramuzza §III): the association's per-axis confidence (c_x, c_y) is the
/// diagonal information of the residual in motion-only, local and global BA (descriptor matches carry c = 1, so
/// weight 1), clamped below at `min_information` so that no residual vanishes; in local mapping a match creates a
/// map point only when min(c_x, c_y) > `min_triangulation_confidence` (the paper's 0.3). Needs a learned
/// association: a descriptor match has no such confidence (the paper, end of §III).
///
/// The χ² outlier test ("in all versions, the BA employs the Huber loss function and the χ² test", §III): with
/// `gate_on_confidence` false (the default) it tests the residual at OF's information 1, the same 2.45-px gate
/// (χ² 5.991) for every match, so the confidence only weights the cost. `gate_on_confidence` true tests g2o's chi2
/// on the weighted information (c in the edge's information, as an ORB-SLAM3 edge would compute it), a gate of
/// 2.45/√c px: with our networks' c ≈ 0.6 it kept the wrong matches OF rejects (docs/learned_association.md).
/// The flow is only the association: a right match's residual is the keypoint's detection noise, whatever c is.
struct LearnedConfidenceWeighting {
  static constexpr bool kNeedsLearnedAssociation = true;
  double min_information = 1e-3;
  float min_triangulation_confidence = 0.3f;
  bool gate_on_confidence = false;

  [[nodiscard]] Vec2d information(int /*octave*/, const Vec2f& confidence, const ScaleLevels& /*levels*/) const {
    const auto clamped = [this](float c) {  // NaN → the floor too
      return static_cast<double>(c) >= min_information ? static_cast<double>(c) : min_information;
    };
    return Vec2d(clamped(confidence.x()), clamped(confidence.y()));
  }
  [[nodiscard]] Vec2d gate_information(int octave, const Vec2f& confidence, const ScaleLevels& levels) const {
    return gate_on_confidence ? information(octave, confidence, levels) : Vec2d(1.0, 1.0);
  }
  [[nodiscard]] bool may_triangulate(const Vec2f& confidence) const {
    return std::min(confidence.x(), confidence.y()) > min_triangulation_confidence;
  }
};

FLOWSLAM_END_NAMESPACE

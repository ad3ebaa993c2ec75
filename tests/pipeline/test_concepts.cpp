// SPDX-License-Identifier: BSD-3-Clause
// Tests: the policy concepts accept the ORB-SLAM3 preset's policies and refuse what does not fit the contracts.
// Ceres (through ceres_backend.hpp / presets.hpp) pulls in glog, whose CHECK replaces Catch2's: include it first.
#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/pipeline/presets.hpp"
#undef CHECK

#include <catch2/catch.hpp>

#include <cmath>

#include "flowslam/frontend/orb_matching.hpp"
#include "flowslam/pipeline/concepts.hpp"
#include "flowslam/pipeline/weighting.hpp"

namespace {

using flowslam::BackendPolicy;
using flowslam::CeresBackend;
using flowslam::FrontendPolicy;
using flowslam::OrbMatching;
using flowslam::PyramidLevelWeighting;
using flowslam::WeightingPolicy;

static_assert(FrontendPolicy<OrbMatching>);
static_assert(WeightingPolicy<PyramidLevelWeighting, OrbMatching>);
static_assert(BackendPolicy<CeresBackend>);
static_assert(!OrbMatching::kLearnedAssociation);
static_assert(!PyramidLevelWeighting::kNeedsLearnedAssociation);

// Swapped roles are refused: each policy satisfies its own concept only.
static_assert(!FrontendPolicy<CeresBackend>);
static_assert(!FrontendPolicy<PyramidLevelWeighting>);
static_assert(!BackendPolicy<OrbMatching>);
static_assert(!BackendPolicy<PyramidLevelWeighting>);
static_assert(!WeightingPolicy<CeresBackend, OrbMatching>);
static_assert(!WeightingPolicy<int, OrbMatching>);

/// A weighting whose information has the wrong type (float instead of Vec2d) does not satisfy the contract.
struct WrongWeighting {
  static constexpr bool kNeedsLearnedAssociation = false;
  [[nodiscard]] float information(int, const flowslam::Vec2f&, const flowslam::ScaleLevels&) const { return 1.0f; }
  [[nodiscard]] flowslam::Vec2d gate_information(int, const flowslam::Vec2f&, const flowslam::ScaleLevels&) const {
    return flowslam::Vec2d::Ones();
  }
  [[nodiscard]] bool may_triangulate(const flowslam::Vec2f&) const { return true; }
};
static_assert(!WeightingPolicy<WrongWeighting, OrbMatching>);

/// A weighting without the χ² test's information does not satisfy the contract either.
struct GatelessWeighting {
  static constexpr bool kNeedsLearnedAssociation = false;
  [[nodiscard]] flowslam::Vec2d information(int, const flowslam::Vec2f&, const flowslam::ScaleLevels&) const {
    return flowslam::Vec2d::Ones();
  }
  [[nodiscard]] bool may_triangulate(const flowslam::Vec2f&) const { return true; }
};
static_assert(!WeightingPolicy<GatelessWeighting, OrbMatching>);

// The preset is the Slam of those three policies.
static_assert(std::is_same_v<flowslam::OrbSlam3, flowslam::Slam<OrbMatching, PyramidLevelWeighting, CeresBackend>>);

}  // namespace

TEST_CASE("PyramidLevelWeighting: information 1/1.2^(2·octave) on both axes, every match may triangulate",
          "[pipeline][concepts]") {
  const PyramidLevelWeighting w;
  const OrbMatching frontend;
  const flowslam::ScaleLevels& levels = frontend.levels();
  REQUIRE(levels.n_levels == 8);
  for (int octave = 0; octave < 8; ++octave) {
    const flowslam::Vec2d info = w.information(octave, flowslam::Vec2f(0.1f, 0.9f), levels);
    CHECK(info.x() == Approx(1.0 / std::pow(1.44, octave)).epsilon(1e-12));
    CHECK(info.y() == info.x());
  }
  CHECK(w.may_triangulate(flowslam::Vec2f(0.0f, 0.0f)));
}

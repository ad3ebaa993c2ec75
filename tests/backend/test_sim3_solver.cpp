// SPDX-License-Identifier: BSD-3-Clause
// Tests of the ORB-SLAM3 Sim3Solver (3-point Horn RANSAC) on synthetic keyframe pairs with scale, noise and outliers.
#include <cmath>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/sim3_solver.hpp"
#include "sim3_scene.hpp"

using namespace flowslam;
using namespace flowslam::backend_test;

namespace {

/// S12 with the given scale, a ~10° rotation and a 0.3 m translation (camera-1 units).
Sim3d make_S12(double scale) {
  return Sim3d(scale, SO3d::exp(Vec3d(0.08, -0.12, 0.05)), Vec3d(0.25, -0.1, 0.15));
}

}  // namespace

TEST_CASE("Sim3Solver: iteration budget follows ORB-SLAM3 SetRansacParameters", "[backend][sim3][ransac]") {
  using Solver = Sim3Solver<PinholeRadtan, PinholeRadtan>;
  Sim3RansacConfig c;
  c.probability = 0.99;
  c.max_iterations = 300;
  c.min_inliers = 20;
  // ε = 0.5: ⌈log 0.01 / log(1 − 0.125)⌉ = ⌈34.49⌉ = 35.
  CHECK(Solver::iteration_budget(40, c) == 35);
  // ε = 0.2: ⌈log 0.01 / log(1 − 0.008)⌉ = 574 → capped at 300.
  CHECK(Solver::iteration_budget(100, c) == 300);
  // ε = 15/30: 35 as well; ε = 15/16: ⌈log 0.01 / log(1 − 0.824)⌉ = 3.
  c.min_inliers = 15;
  CHECK(Solver::iteration_budget(30, c) == 35);
  CHECK(Solver::iteration_budget(16, c) == 3);
  // min_inliers == N: a single iteration (ORB-SLAM3's special case).
  CHECK(Solver::iteration_budget(15, c) == 1);
  // A small cap wins.
  c.max_iterations = 10;
  CHECK(Solver::iteration_budget(30, c) == 10);
}

TEMPLATE_TEST_CASE("Sim3Solver: recovers S12 and the inliers with 40 % outliers", "[backend][sim3][ransac]",
                   PinholeRadtan, KannalaBrandt) {
  const TestType camera = example_camera<TestType>();
  int trials = 0;
  for (const double scale : {0.5, 1.0, 1.7, 3.0}) {
    std::mt19937 rng(100 + static_cast<unsigned>(scale * 10));
    const Sim3d S12 = make_S12(scale);
    const Scene scene = make_scene(rng, camera, camera, S12, 100, 0.4);

    for (const int min_inliers : {20, 45}) {
      Sim3RansacConfig config;
      config.min_inliers = min_inliers;
      config.seed = 7;
      const Sim3RansacResult r = sim3_ransac(scene.matches, camera, camera, config);
      INFO("scale " << scale << ", min_inliers " << min_inliers << ", iterations " << r.iterations);
      REQUIRE(r.S12.has_value());
      CHECK(r.n_inliers > min_inliers);
      CHECK(r.inliers.size() == scene.matches.size());
      CHECK_FALSE(r.no_more);
      // A minimal 3-point model from noisy points: close, not exact.
      CHECK(std::abs(r.S12->scale() / scale - 1.0) < 0.05);
      CHECK(rotation_error_deg(*r.S12, S12) < 2.0);
      CHECK((r.S12->translation() - S12.translation()).norm() < 0.1 * scale + 0.1);
      // No wrong match is ever accepted, and the count agrees with the mask.
      int count = 0, wrong = 0;
      for (std::size_t i = 0; i < r.inliers.size(); ++i) {
        if (!r.inliers[i]) continue;
        ++count;
        if (!scene.is_inlier[i]) ++wrong;
      }
      CHECK(count == r.n_inliers);
      CHECK(wrong == 0);
      // The true inliers are (almost) all found: the noise is well inside the 9.21σ² gate.
      CHECK(count - wrong >= 54);
      ++trials;
    }
  }
  CHECK(trials == 8);
}

TEST_CASE("Sim3Solver: the true S12 keeps the true inliers, and fix_scale pins the scale to 1",
          "[backend][sim3][ransac]") {
  const PinholeRadtan camera = euroc_camera();
  std::mt19937 rng(5);
  const Sim3d S12 = make_S12(1.0);
  const Scene scene = make_scene(rng, camera, camera, S12, 80, 0.4);
  Sim3RansacConfig config;
  config.fix_scale = true;
  config.min_inliers = 40;
  Sim3Solver<PinholeRadtan, PinholeRadtan> solver(scene.matches, camera, camera, config);
  std::vector<bool> mask;
  const int count = solver.check_inliers(S12, mask);
  int recall = 0, wrong = 0;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (mask[i] && scene.is_inlier[i]) ++recall;
    if (mask[i] && !scene.is_inlier[i]) ++wrong;
  }
  CHECK(count == recall + wrong);
  CHECK(recall == 48);  // every true inlier (noise ≪ the 9.21σ² gate)
  CHECK(wrong == 0);

  const Sim3RansacResult r = solver.iterate(solver.max_iterations());
  REQUIRE(r.S12.has_value());
  CHECK(r.S12->scale() == 1.0);
  CHECK(rotation_error_deg(*r.S12, S12) < 2.0);
  CHECK(r.n_inliers > 40);
}

TEST_CASE("Sim3Solver: deterministic for a seed, and batches give the one-shot answer", "[backend][sim3][ransac]") {
  const PinholeRadtan pinhole = euroc_camera();
  const AnyCamera camera1(pinhole);
  const AnyCamera camera2(pinhole.scaled(1.0, 1.0));
  std::mt19937 rng(21);
  const Scene scene = make_scene(rng, pinhole, pinhole, make_S12(2.2), 120, 0.4);

  Sim3RansacConfig config;
  config.min_inliers = 50;
  config.seed = 1234;
  const Sim3RansacResult a = sim3_ransac(scene.matches, camera1, camera2, config);
  const Sim3RansacResult b = sim3_ransac(scene.matches, camera1, camera2, config);
  REQUIRE(a.S12.has_value());
  REQUIRE(b.S12.has_value());
  CHECK(a.iterations == b.iterations);
  CHECK(a.n_inliers == b.n_inliers);
  CHECK(a.inliers == b.inliers);
  CHECK(a.S12->matrix() == b.S12->matrix());

  // ORB-SLAM3's loop: batches of 20 until converged or out of iterations (and batches of 1).
  for (const int batch : {1, 20}) {
    Sim3Solver<AnyCamera, AnyCamera> solver(scene.matches, camera1, camera2, config);
    Sim3RansacResult r;
    int calls = 0;
    do {
      r = solver.iterate(batch);
      ++calls;
    } while (!r.S12 && !r.no_more);
    REQUIRE(r.S12.has_value());
    CHECK(r.iterations == a.iterations);
    CHECK(r.inliers == a.inliers);
    CHECK(r.S12->matrix() == a.S12->matrix());
    CHECK(calls == (a.iterations + batch - 1) / batch);
  }

  // Another seed draws other hypotheses but lands on a model just as good.
  config.seed = 99;
  const Sim3RansacResult c = sim3_ransac(scene.matches, camera1, camera2, config);
  REQUIRE(c.S12.has_value());
  CHECK(std::abs(c.S12->scale() / 2.2 - 1.0) < 0.05);
}

TEST_CASE("Sim3Solver: fails cleanly without enough matches or inliers", "[backend][sim3][ransac]") {
  const PinholeRadtan camera = euroc_camera();
  std::mt19937 rng(3);
  const Scene scene = make_scene(rng, camera, camera, make_S12(1.5), 60, 0.0);

  SECTION("fewer matches than min_inliers: no_more at once, nothing drawn") {
    const std::vector<Sim3Correspondence> few(scene.matches.begin(), scene.matches.begin() + 19);
    Sim3RansacConfig config;
    config.min_inliers = 20;
    const Sim3RansacResult r = sim3_ransac(few, camera, camera, config);
    CHECK_FALSE(r.S12.has_value());
    CHECK(r.no_more);
    CHECK(r.iterations == 0);
    CHECK(r.n_inliers == 0);
    CHECK(r.inliers == std::vector<bool>(19, false));
  }
  SECTION("fewer than 3 matches") {
    const std::vector<Sim3Correspondence> two(scene.matches.begin(), scene.matches.begin() + 2);
    Sim3RansacConfig config;
    config.min_inliers = 0;
    const Sim3RansacResult r = sim3_ransac(two, camera, camera, config);
    CHECK_FALSE(r.S12.has_value());
    CHECK(r.no_more);
  }
  SECTION("all matches wrong: the whole budget runs and nothing converges") {
    Scene bad = make_scene(rng, camera, camera, make_S12(1.5), 60, 1.0);
    Sim3RansacConfig config;
    config.min_inliers = 15;
    config.max_iterations = 300;
    Sim3Solver<PinholeRadtan, PinholeRadtan> solver(bad.matches, camera, camera, config);
    const Sim3RansacResult r = solver.iterate(1000);
    CHECK_FALSE(r.S12.has_value());
    CHECK(r.no_more);
    CHECK(r.iterations == solver.max_iterations());
    CHECK(r.n_inliers == 0);
    CHECK(r.best_n_inliers <= 15);
    // Further calls draw nothing more.
    const Sim3RansacResult again = solver.iterate(20);
    CHECK(again.no_more);
    CHECK(again.iterations == r.iterations);
  }
  SECTION("exactly min_inliers inliers does not converge (ORB-SLAM3 needs more than min_inliers)") {
    // 20 exact inliers among 40: a perfect model has 20 inliers, not > 20.
    Scene half = make_scene(rng, camera, camera, make_S12(1.5), 40, 0.5, 0.0, 0.0);
    Sim3RansacConfig config;
    config.min_inliers = 20;
    const Sim3RansacResult r = sim3_ransac(half.matches, camera, camera, config);
    CHECK_FALSE(r.S12.has_value());
    CHECK(r.no_more);
    CHECK(r.best_n_inliers == 20);
    config.min_inliers = 19;
    const Sim3RansacResult r19 = sim3_ransac(half.matches, camera, camera, config);
    REQUIRE(r19.S12.has_value());
    CHECK(r19.n_inliers == 20);
  }
}

TEST_CASE("Sim3Solver: points behind a camera are outliers", "[backend][sim3][ransac]") {
  const PinholeRadtan camera = euroc_camera();
  std::mt19937 rng(8);
  const Sim3d S12 = make_S12(1.0);
  Scene scene = make_scene(rng, camera, camera, S12, 30, 0.0, 0.0, 0.0);
  // Mirror one match through both camera centres: the pinhole projection of −p equals that of p (same pixel), but the
  // point is behind both cameras.
  Sim3Correspondence& m = scene.matches[0];
  const Sim3d S21 = S12.inverse();
  const Vec3d p1 = m.p1_cam1;
  m.p1_cam1 = -p1;
  m.p2_cam2 = S21 * m.p1_cam1;
  Sim3Solver<PinholeRadtan, PinholeRadtan> solver(scene.matches, camera, camera, Sim3RansacConfig{});
  std::vector<bool> mask;
  CHECK(solver.check_inliers(S12, mask) == 29);
  CHECK_FALSE(mask[0]);
  CHECK(mask[1]);
}

TEST_CASE("Sim3Solver: use_point_projections compares against π(p) (ORB-SLAM3's reference pixels)",
          "[backend][sim3][ransac]") {
  const PinholeRadtan camera = euroc_camera();
  std::mt19937 rng(12);
  const Sim3d S12 = make_S12(0.8);
  Scene scene = make_scene(rng, camera, camera, S12, 30, 0.0, 0.0, 0.0);
  // Keypoints far from their points' projections: outliers against the keypoints, inliers against π(p).
  for (Sim3Correspondence& m : scene.matches) {
    m.pixel1 += Vec2d(40.0, 0.0);
    m.pixel2 += Vec2d(0.0, -40.0);
  }
  Sim3RansacConfig config;
  Sim3Solver<PinholeRadtan, PinholeRadtan> with_pixels(scene.matches, camera, camera, config);
  config.use_point_projections = true;
  Sim3Solver<PinholeRadtan, PinholeRadtan> with_points(scene.matches, camera, camera, config);
  std::vector<bool> mask;
  CHECK(with_pixels.check_inliers(S12, mask) == 0);
  CHECK(with_points.check_inliers(S12, mask) == 30);
}

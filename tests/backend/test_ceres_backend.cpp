// SPDX-License-Identifier: BSD-3-Clause
// Tests of CeresBackend: ORB-SLAM3 motion-only BA with gross outliers, bundle adjustment (gauge, robust loss,
// abort flag, depth gate) and bit-identical repeat runs, on synthetic scenes with a known truth.
#include <atomic>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

// Ceres pulls in glog, whose CHECK macro would silently replace Catch2's: the Ceres headers come first, glog's
// CHECK is dropped, then Catch2 defines its own.
#include "flowslam/backend/ceres/ceres_backend.hpp"
#undef CHECK
#include <catch2/catch.hpp>

#include "flowslam/backend/problem.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/se3.hpp"

using namespace flowslam;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

PinholeRadtan euroc_camera() {
  return PinholeRadtan(752, 480, 458.654, 457.296, 367.215, 248.375,
                       {.k1 = -0.28340811, .k2 = 0.07395907, .p1 = 0.00019359, .p2 = 1.76187114e-05});
}
KannalaBrandt tumvi_camera() {
  return KannalaBrandt(512, 512, 190.978477, 190.973307, 254.931706, 256.897442,
                       {.k1 = 0.0034823894022493434, .k2 = 0.0007150348452162257, .k3 = -0.0020532361418706202,
                        .k4 = 0.00020293673591811182});
}

double rotation_error_deg(const SE3d& a, const SE3d& b) { return (a.so3().inverse() * b.so3()).log().norm() / kDeg; }
/// Distance between the camera centres.
double centre_error(const SE3d& a, const SE3d& b) {
  return (a.inverse().translation() - b.inverse().translation()).norm();
}

/// A motion-only BA problem: n matches seen from T_true, ORB-SLAM3-like octaves (σ = 1.2^octave, Ω = I/σ²),
/// pixel noise N(0, σ²) per axis (optionally truncated at 1.5σ, so no inlier can exceed the χ² gate), and
/// round(outlier_fraction·n) gross outliers displaced by 15σ–60σ.
struct PoseScene {
  SE3d T_true;
  PoseProblem problem;
  std::vector<bool> gross;
};
template <typename C>
PoseScene make_pose_scene(const C& camera, int n, double outlier_fraction, bool truncated, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PoseScene s;
  s.T_true = SE3d::exp((Vec6d() << 0.3, -0.2, 0.5, 0.1, -0.2, 0.05).finished());
  const int n_gross = static_cast<int>(std::lround(outlier_fraction * n));
  while (static_cast<int>(s.problem.size()) < n) {
    const Vec3d p_cam = Vec3d(0.7 * u(rng), 0.5 * u(rng), 1.0) * (5.0 + 3.0 * u(rng));
    const auto px = camera.project_checked(p_cam);
    if (!px || px->x() < 0 || px->y() < 0 || px->x() > camera.width() || px->y() > camera.height()) continue;
    const int octave = static_cast<int>(rng() % 8);
    const double sigma = std::pow(1.2, octave);
    Vec2d noise(gauss(rng), gauss(rng));
    if (truncated) noise = noise.cwiseMax(-1.5).cwiseMin(1.5);
    const bool is_gross = static_cast<int>(s.problem.size()) < n_gross;
    if (is_gross) {
      const double angle = 3.14159 * u(rng);
      noise = Vec2d(std::cos(angle), std::sin(angle)) * (37.5 + 22.5 * u(rng));
    }
    s.problem.add(s.T_true.inverse() * p_cam, *px + sigma * noise, Vec2d::Constant(1.0 / (sigma * sigma)));
    s.gross.push_back(is_gross);
  }
  // Interleave the outliers (they were generated first) with a fixed permutation.
  std::vector<int> order(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = (i * 7919) % n;
  PoseProblem shuffled;
  std::vector<bool> gross;
  for (const int i : order) {
    const auto k = static_cast<std::size_t>(i);
    shuffled.add(s.problem.points_world[k], s.problem.pixels[k], s.problem.information[k]);
    gross.push_back(s.gross[k]);
  }
  s.problem = shuffled;
  s.gross = gross;
  // Start from a perturbed pose: ~8 cm and ~3°, like a constant-velocity prediction.
  s.problem.T_cam_world = s.T_true * SE3d::exp((Vec6d() << 0.05, -0.04, 0.06, 0.03, -0.04, 0.02).finished());
  return s;
}

/// A 5-camera, 200-point scene: cameras on a 2 m line, yawed towards the cloud centre, points in a box 4–7 m ahead.
struct BundleScene {
  std::vector<SE3d> T_true;
  std::vector<Vec3d> points_true;
  BundleProblem problem;
  std::vector<bool> gross;
};
BundleScene make_bundle_scene(const PinholeRadtan& camera, int num_fixed, double noise_px, double gross_fraction,
                              unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  BundleScene s;
  for (int i = 0; i < 5; ++i) {
    const double x = -1.0 + 0.5 * i;
    const SO3d R_world_cam = SO3d::exp(Vec3d(0.02 * i, -0.1 * x, 0.01 * i));
    const SE3d T_world_cam(R_world_cam, Vec3d(x, 0.05 * i, 0.1 * i));
    s.T_true.push_back(T_world_cam.inverse());
  }
  for (int j = 0; j < 200; ++j) s.points_true.emplace_back(2.0 * u(rng), 1.2 * u(rng), 5.5 + 1.5 * u(rng));

  for (int i = 0; i < 5; ++i) {
    const SE3d T_init = i < num_fixed ? s.T_true[static_cast<std::size_t>(i)]
                                      : s.T_true[static_cast<std::size_t>(i)] *
                                            SE3d::exp((Vec6d() << 0.02 * u(rng), 0.02 * u(rng), 0.02 * u(rng),
                                                       0.5 * kDeg * u(rng), 0.5 * kDeg * u(rng), 0.5 * kDeg * u(rng))
                                                          .finished());
    s.problem.add_pose(T_init, i < num_fixed);
  }
  for (const Vec3d& p : s.points_true) s.problem.add_point(p + 0.05 * Vec3d(u(rng), u(rng), u(rng)));
  for (int j = 0; j < 200; ++j)
    for (int i = 0; i < 5; ++i) {
      const Vec3d p_cam = s.T_true[static_cast<std::size_t>(i)] * s.points_true[static_cast<std::size_t>(j)];
      const auto px = camera.project_checked(p_cam);
      if (!px || px->x() < 0 || px->y() < 0 || px->x() > camera.width() || px->y() > camera.height()) continue;
      Vec2d pixel = *px + noise_px * Vec2d(gauss(rng), gauss(rng));
      const bool is_gross = (rng() % 1000) < static_cast<unsigned>(gross_fraction * 1000.0);
      if (is_gross) pixel += Vec2d(u(rng) > 0 ? 1 : -1, u(rng) > 0 ? 1 : -1) * (30.0 + 20.0 * (u(rng) + 1.0));
      s.problem.observations.push_back({.pose = i, .point = j, .pixel = pixel, .information = Vec2d::Ones()});
      s.gross.push_back(is_gross);
    }
  return s;
}

double max_pose_error_m(const BundleScene& s) {
  double e = 0.0;
  for (std::size_t i = 0; i < s.T_true.size(); ++i) e = std::max(e, centre_error(s.problem.T_cam_world[i], s.T_true[i]));
  return e;
}
double max_rotation_error_deg(const BundleScene& s) {
  double e = 0.0;
  for (std::size_t i = 0; i < s.T_true.size(); ++i)
    e = std::max(e, rotation_error_deg(s.problem.T_cam_world[i], s.T_true[i]));
  return e;
}
double rms_point_error(const BundleScene& s) {
  double sum = 0.0;
  for (std::size_t j = 0; j < s.points_true.size(); ++j)
    sum += (s.problem.points_world[j] - s.points_true[j]).squaredNorm();
  return std::sqrt(sum / static_cast<double>(s.points_true.size()));
}

template <typename T> bool bit_identical(const T& a, const T& b) { return std::memcmp(&a, &b, sizeof(T)) == 0; }

bool same_bits(const BundleProblem& a, const BundleProblem& b) {
  for (std::size_t i = 0; i < a.T_cam_world.size(); ++i) {
    double pa[7], pb[7];
    a.T_cam_world[i].to_params(pa);
    b.T_cam_world[i].to_params(pb);
    if (std::memcmp(pa, pb, sizeof(pa)) != 0) return false;
  }
  for (std::size_t j = 0; j < a.points_world.size(); ++j)
    if (!bit_identical(a.points_world[j], b.points_world[j])) return false;
  return true;
}

/// Counts projections and raises the abort flag after `limit` of them (only the Jacobian overload: it also
/// exercises the costs' fallback for cameras without project<T>).
struct AbortingCamera {
  const PinholeRadtan* camera;
  std::atomic<bool>* abort;
  long limit;
  mutable long calls = 0;
  Vec2d project(const Vec3d& p_cam, Mat<double, 2, 3>& J_pix_pcam) const {
    if (++calls > limit) abort->store(true);
    return camera->project(p_cam, J_pix_pcam);
  }
};

}  // namespace

TEST_CASE("optimize_pose recovers the pose and flags exactly the gross outliers (truncated noise)",
          "[backend][pose]") {
  const PinholeRadtan camera = euroc_camera();
  const CeresBackend backend;
  for (const int n : {60, 150, 400}) {
    PoseScene s = make_pose_scene(camera, n, 0.2, true, 100u + static_cast<unsigned>(n));
    const SE3d T_initial = s.problem.T_cam_world;
    const int inliers = backend.optimize_pose(camera, s.problem);
    int n_gross = 0;
    for (const bool g : s.gross) n_gross += g ? 1 : 0;
    INFO("n = " << n);
    CHECK(inliers == n - n_gross);
    REQUIRE(s.problem.outlier.size() == static_cast<std::size_t>(n));
    CHECK(s.problem.outlier == s.gross);
    CHECK(centre_error(s.problem.T_cam_world, s.T_true) < 0.02);
    CHECK(rotation_error_deg(s.problem.T_cam_world, s.T_true) < 0.15);
    CHECK(centre_error(T_initial, s.T_true) > 0.05);  // it really moved
  }
}

TEST_CASE("optimize_pose with Gaussian noise: every gross outlier and about 5 % of the inliers are flagged",
          "[backend][pose]") {
  // Untruncated noise: an inlier exceeds χ²₂ = 5.991 with probability 5 %, so ORB-SLAM3's rule flags ~5 % of the
  // inliers too; the gross outliers (≥ 15σ) are all caught. Also through AnyCamera and a fisheye model.
  const AnyCamera camera(tumvi_camera());
  const CeresBackend backend;
  PoseScene s = make_pose_scene(tumvi_camera(), 300, 0.2, false, 42u);
  const int inliers = backend.optimize_pose(camera, s.problem);
  int missed = 0, false_alarms = 0, flagged = 0;
  for (std::size_t i = 0; i < s.gross.size(); ++i) {
    if (s.gross[i] && !s.problem.outlier[i]) ++missed;
    if (!s.gross[i] && s.problem.outlier[i]) ++false_alarms;
    if (s.problem.outlier[i]) ++flagged;
  }
  CHECK(missed == 0);
  CHECK(false_alarms <= 24);  // 10 % of the 240 inliers (expected ≈ 12)
  CHECK(inliers == 300 - flagged);
  // f ≈ 190 px and σ up to 3.6 px: about 0.6° of bearing noise per match, coupled rotation/translation errors.
  INFO("centre error " << centre_error(s.problem.T_cam_world, s.T_true) << " m, rotation error "
                       << rotation_error_deg(s.problem.T_cam_world, s.T_true) << " deg");
  CHECK(centre_error(s.problem.T_cam_world, s.T_true) < 0.05);
  CHECK(rotation_error_deg(s.problem.T_cam_world, s.T_true) < 0.5);
}

TEST_CASE("optimize_pose returns 0 and leaves the pose untouched with fewer than 3 matches", "[backend][pose]") {
  const PinholeRadtan camera = euroc_camera();
  const CeresBackend backend;
  PoseScene s = make_pose_scene(camera, 10, 0.0, true, 3u);
  for (const std::size_t keep : {std::size_t{0}, std::size_t{1}, std::size_t{2}}) {
    PoseProblem p;
    p.T_cam_world = s.problem.T_cam_world;
    for (std::size_t i = 0; i < keep; ++i) p.add(s.problem.points_world[i], s.problem.pixels[i], s.problem.information[i]);
    CHECK(backend.optimize_pose(camera, p) == 0);
    CHECK(p.outlier.size() == keep);
    CHECK(p.T_cam_world.matrix() == s.problem.T_cam_world.matrix());
  }
  // Three good matches are enough to run (and keep all three as inliers).
  PoseProblem three;
  three.T_cam_world = s.T_true;
  for (std::size_t i = 0; i < 3; ++i)
    three.add(s.problem.points_world[i], s.problem.pixels[i], s.problem.information[i]);
  CHECK(backend.optimize_pose(camera, three) == 3);
}

TEST_CASE("optimize_pose follows the configured schedule", "[backend][pose]") {
  const PinholeRadtan camera = euroc_camera();
  PoseScene s = make_pose_scene(camera, 200, 0.2, true, 9u);
  // One plain least-squares round over everything cannot ignore the outliers: the pose is visibly worse.
  PoseOptimizationConfig one_round;
  one_round.rounds = 1;
  one_round.robust_rounds = 0;
  PoseProblem naive = s.problem;
  CeresBackend(CeresBackend::Config{one_round}).optimize_pose(camera, naive);
  PoseProblem full = s.problem;
  CeresBackend().optimize_pose(camera, full);
  CHECK(centre_error(full.T_cam_world, s.T_true) < 0.5 * centre_error(naive.T_cam_world, s.T_true));
  // min_edges larger than the inlier count stops after the first round (the result is still classified).
  PoseOptimizationConfig strict;
  strict.min_edges = 1000;
  PoseProblem early = s.problem;
  const int inliers = CeresBackend(CeresBackend::Config{strict}).optimize_pose(camera, early);
  CHECK(inliers > 0);
  CHECK(early.outlier.size() == 200);
}

TEST_CASE("The χ² gate weighs the residual with information ⊙ gate_factor, the cost with information alone",
          "[backend][pose][ba][gate]") {
  // 60 exact matches at information 0.5 (OF-U's c = 0.5) and one displaced by 3 px along x: its χ² is 0.5·9 = 4.5
  // under g2o's chi2 (an inlier at 5.991) and 9 with gate_factor 2 = 1/c (an outlier, as OF's gate in pixels).
  const PinholeRadtan camera = euroc_camera();
  const CeresBackend backend;
  const PoseScene s = make_pose_scene(camera, 61, 0.0, true, 5u);
  const auto problem_with = [&](const Vec2d& gate) {
    PoseProblem p;
    p.T_cam_world = s.problem.T_cam_world;
    for (std::size_t i = 0; i < s.problem.size(); ++i) {
      const Vec2d exact = camera.project(s.T_true * s.problem.points_world[i]);
      p.add(s.problem.points_world[i], exact + (i == 0 ? Vec2d(3.0, 0.0) : Vec2d::Zero()), Vec2d::Constant(0.5), gate);
    }
    return p;
  };
  PoseProblem weighted = problem_with(Vec2d::Ones());
  PoseProblem gated = problem_with(Vec2d::Constant(2.0));
  CHECK(backend.optimize_pose(camera, weighted) == 61);
  CHECK_FALSE(weighted.outlier[0]);
  CHECK(backend.optimize_pose(camera, gated) == 60);
  CHECK(gated.outlier[0]);
  CHECK(centre_error(gated.T_cam_world, s.T_true) < 1e-3);
  CHECK(centre_error(weighted.T_cam_world, s.T_true) < 0.02);
  // A problem filled without add (gate_factor empty) gets g2o's chi2.
  PoseProblem bare = problem_with(Vec2d::Constant(2.0));
  bare.gate_factor.clear();
  CHECK(backend.optimize_pose(camera, bare) == 61);

  // bundle_adjust reports χ² = Σ gate_factor_a · information_a · r_a²: twice g2o's chi2 with factor 2.
  BundleProblem bundle;
  bundle.add_pose(s.T_true, true);
  bundle.add_point(s.problem.points_world[0]);
  const Vec2d pixel = camera.project(s.T_true * s.problem.points_world[0]) + Vec2d(3.0, 1.0);
  bundle.observations.push_back({.pose = 0, .point = 0, .pixel = pixel, .information = Vec2d::Constant(0.5)});
  bundle.observations.push_back(
      {.pose = 0, .point = 0, .pixel = pixel, .information = Vec2d::Constant(0.5), .gate_factor = Vec2d(2.0, 4.0)});
  BundleConfig no_iterations;
  no_iterations.iterations = 0;
  const BundleResult result = backend.bundle_adjust(camera, bundle, no_iterations);
  REQUIRE(result.chi2.size() == 2);
  CHECK(result.chi2[0] == Approx(0.5 * 10.0));
  CHECK_FALSE(result.outlier[0]);
  CHECK(result.chi2[1] == Approx(0.5 * (2.0 * 9.0 + 4.0 * 1.0)));
  CHECK(result.outlier[1]);
}

TEST_CASE("bundle_adjust converges to the truth with two poses fixed (noise-free)", "[backend][ba]") {
  const PinholeRadtan camera = euroc_camera();
  BundleScene s = make_bundle_scene(camera, 2, 0.0, 0.0, 1u);
  REQUIRE(s.problem.observations.size() > 800);
  const double initial_pose_error = max_pose_error_m(s);
  const double initial_point_error = rms_point_error(s);
  BundleConfig config;
  config.iterations = 20;
  const BundleResult result = CeresBackend().bundle_adjust(camera, s.problem, config);
  CHECK(initial_pose_error > 0.01);
  CHECK(initial_point_error > 0.03);
  CHECK(max_pose_error_m(s) < 1e-6);
  CHECK(max_rotation_error_deg(s) < 1e-5);
  CHECK(rms_point_error(s) < 1e-5);
  CHECK(result.iterations >= 1);
  CHECK(result.iterations <= 20);
  CHECK_FALSE(result.aborted);
  REQUIRE(result.chi2.size() == s.problem.observations.size());
  double max_chi2 = 0.0;
  for (const double c : result.chi2) max_chi2 = std::max(max_chi2, c);
  CHECK(max_chi2 < 1e-8);
  for (const bool o : result.outlier) CHECK_FALSE(o);
  // The fixed poses did not move at all.
  CHECK(s.problem.T_cam_world[0].matrix() == s.T_true[0].matrix());
  CHECK(s.problem.T_cam_world[1].matrix() == s.T_true[1].matrix());
}

TEST_CASE("bundle_adjust with only the first pose fixed converges up to the monocular scale", "[backend][ba]") {
  const PinholeRadtan camera = euroc_camera();
  BundleScene s = make_bundle_scene(camera, 1, 0.0, 0.0, 2u);
  BundleConfig config;
  config.iterations = 30;
  const BundleResult result = CeresBackend().bundle_adjust(camera, s.problem, config);
  double max_chi2 = 0.0;
  for (const double c : result.chi2) max_chi2 = std::max(max_chi2, c);
  CHECK(max_chi2 < 1e-6);
  // Gauge: a scale s about camera 0 (its pose is fixed). Align with the baseline to camera 1, then compare all.
  const SE3d& T0 = s.T_true[0];
  const auto centre = [](const SE3d& T) { return Vec3d(T.inverse().translation()); };
  const double scale = (centre(s.problem.T_cam_world[1]) - centre(T0)).norm() / (centre(s.T_true[1]) - centre(T0)).norm();
  CHECK(std::abs(scale - 1.0) < 0.1);
  const auto align = [&](const Vec3d& p_world) { return Vec3d(T0.inverse() * Vec3d(scale * (T0 * p_world))); };
  for (std::size_t i = 0; i < 5; ++i) {
    CHECK((centre(s.problem.T_cam_world[i]) - align(centre(s.T_true[i]))).norm() < 1e-5);
    CHECK(rotation_error_deg(s.problem.T_cam_world[i], s.T_true[i]) < 1e-4);
  }
  double worst = 0.0;
  for (std::size_t j = 0; j < s.points_true.size(); ++j)
    worst = std::max(worst, (s.problem.points_world[j] - align(s.points_true[j])).norm());
  CHECK(worst < 1e-4);
}

TEST_CASE("bundle_adjust: Huber resists gross outliers that pull plain least squares away", "[backend][ba]") {
  const PinholeRadtan camera = euroc_camera();
  const BundleScene base = make_bundle_scene(camera, 2, 0.5, 0.08, 4u);
  int n_gross = 0;
  for (const bool g : base.gross) n_gross += g ? 1 : 0;
  REQUIRE(n_gross > 40);

  BundleScene robust = base;
  BundleConfig robust_config;
  robust_config.iterations = 20;
  const BundleResult robust_result = CeresBackend().bundle_adjust(camera, robust.problem, robust_config);

  BundleScene plain = base;
  BundleConfig plain_config = robust_config;
  plain_config.robust = false;
  const BundleResult plain_result = CeresBackend().bundle_adjust(camera, plain.problem, plain_config);

  // The noise-limited reference: the same scene without the gross observations, plain least squares.
  BundleScene clean = base;
  clean.problem.observations.clear();
  for (std::size_t k = 0; k < base.gross.size(); ++k)
    if (!base.gross[k]) clean.problem.observations.push_back(base.problem.observations[k]);
  CeresBackend().bundle_adjust(camera, clean.problem, plain_config);
  int mismatched = 0;
  for (std::size_t k = 0; k < base.gross.size(); ++k) mismatched += robust_result.outlier[k] != base.gross[k] ? 1 : 0;

  INFO("pose error: robust " << max_pose_error_m(robust) << " m, plain " << max_pose_error_m(plain)
                             << " m, clean reference " << max_pose_error_m(clean) << " m");
  INFO("point rms: robust " << rms_point_error(robust) << " m, plain " << rms_point_error(plain)
                            << " m, clean reference " << rms_point_error(clean) << " m");
  INFO("outlier flags that differ from the truth: " << mismatched << " of " << base.gross.size());
  // Huber (δ = √5.991) still pulls with a bounded force: a few times the clean error, far below plain LS.
  CHECK(max_pose_error_m(robust) < 0.02);
  CHECK(max_pose_error_m(robust) < 0.25 * max_pose_error_m(plain));
  CHECK(rms_point_error(robust) < 4.0 * rms_point_error(clean));
  CHECK(rms_point_error(robust) < 0.25 * rms_point_error(plain));
  // σ = 0.5 px: an inlier needs a 4.9σ error to exceed the gate, a gross outlier has ≥ 30 px; the Huber bias
  // leaves a handful of flags wrong (6 of 1000 here).
  CHECK(mismatched <= 10);
  int plain_flagged = 0;
  for (const bool o : plain_result.outlier) plain_flagged += o ? 1 : 0;
  CHECK(plain_flagged > 0);
}

TEST_CASE("bundle_adjust honours the abort flag and the depth gate", "[backend][ba][abort]") {
  const PinholeRadtan camera = euroc_camera();
  const CeresBackend backend;
  BundleConfig config;
  config.iterations = 10;

  SECTION("already raised: nothing moves, the result is evaluated at the input") {
    BundleScene s = make_bundle_scene(camera, 1, 0.5, 0.0, 5u);
    // One extra point behind camera 0 whose (mirrored) pinhole projection matches its pixel exactly.
    const Vec3d behind = s.T_true[0].inverse() * Vec3d(0.3, -0.2, -4.0);
    const int j = s.problem.add_point(behind);
    s.problem.observations.push_back(
        {.pose = 0, .point = j, .pixel = camera.project<double>(s.T_true[0] * behind), .information = Vec2d::Ones()});
    const BundleProblem before = s.problem;
    const std::atomic<bool> abort{true};
    const BundleResult result = backend.bundle_adjust(camera, s.problem, config, &abort);
    CHECK(result.aborted);
    CHECK(result.iterations == 0);
    CHECK(same_bits(before, s.problem));
    REQUIRE(result.chi2.size() == s.problem.observations.size());
    CHECK(result.chi2.back() < 1e-12);
    CHECK(result.outlier.back());  // depth ≤ 0 although χ² ≈ 0
  }
  SECTION("raised during the run: stops early, keeps the progress made") {
    BundleScene s = make_bundle_scene(camera, 2, 0.5, 0.0, 6u);
    const double initial_error = rms_point_error(s);
    std::atomic<bool> abort{false};
    const AbortingCamera aborting{&camera, &abort, static_cast<long>(3 * s.problem.observations.size())};
    const BundleResult result = backend.bundle_adjust(aborting, s.problem, config, &abort);
    CHECK(result.aborted);
    CHECK(result.iterations >= 1);
    CHECK(result.iterations < config.iterations);
    CHECK(rms_point_error(s) < initial_error);
  }
  SECTION("null flag and a flag that stays false run to completion") {
    BundleScene a = make_bundle_scene(camera, 2, 0.5, 0.0, 7u);
    BundleScene b = a;
    const std::atomic<bool> never{false};
    const BundleResult ra = backend.bundle_adjust(camera, a.problem, config, nullptr);
    const BundleResult rb = backend.bundle_adjust(camera, b.problem, config, &never);
    CHECK_FALSE(ra.aborted);
    CHECK_FALSE(rb.aborted);
    CHECK(ra.iterations == rb.iterations);
    CHECK(same_bits(a.problem, b.problem));
  }
}

TEST_CASE("bundle_adjust returns at once without observations", "[backend][ba]") {
  const PinholeRadtan camera = euroc_camera();
  BundleProblem empty;
  const BundleResult r0 = CeresBackend().bundle_adjust(camera, empty, BundleConfig{});
  CHECK(r0.chi2.empty());
  CHECK(r0.iterations == 0);
  BundleProblem no_obs;
  no_obs.add_pose(SE3d(), false);
  no_obs.add_point(Vec3d(0, 0, 3));
  const BundleProblem before = no_obs;
  const BundleResult r1 = CeresBackend().bundle_adjust(camera, no_obs, BundleConfig{});
  CHECK(r1.iterations == 0);
  CHECK(same_bits(before, no_obs));
}

TEST_CASE("CeresBackend is deterministic: repeated runs are bit-identical", "[backend][determinism]") {
  const PinholeRadtan camera = euroc_camera();
  const CeresBackend backend;
  {
    const PoseScene s = make_pose_scene(camera, 300, 0.2, false, 77u);
    PoseProblem a = s.problem, b = s.problem;
    const int na = backend.optimize_pose(camera, a);
    const int nb = backend.optimize_pose(camera, b);
    CHECK(na == nb);
    CHECK(a.outlier == b.outlier);
    double pa[7], pb[7];
    a.T_cam_world.to_params(pa);
    b.T_cam_world.to_params(pb);
    CHECK(std::memcmp(pa, pb, sizeof(pa)) == 0);
  }
  {
    const BundleScene s = make_bundle_scene(camera, 1, 0.5, 0.05, 8u);
    BundleProblem a = s.problem, b = s.problem;
    const BundleResult ra = backend.bundle_adjust(camera, a, BundleConfig{});
    const BundleResult rb = backend.bundle_adjust(camera, b, BundleConfig{});
    CHECK(same_bits(a, b));
    CHECK(ra.iterations == rb.iterations);
    CHECK(ra.outlier == rb.outlier);
    CHECK(std::memcmp(ra.chi2.data(), rb.chi2.data(), ra.chi2.size() * sizeof(double)) == 0);
  }
}

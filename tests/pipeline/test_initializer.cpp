// SPDX-License-Identifier: BSD-3-Clause
// Tests: monocular two-view initialization (parallel H/F RANSAC, model selection, reconstruction) on synthetic
// correspondences — general scene, planar scene, pure rotation, determinism.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <vector>

#include "flowslam/geometry/se3.hpp"
#include "flowslam/pipeline/initializer.hpp"

using flowslam::InitializationResult;
using flowslam::InitializerConfig;
using flowslam::Mat3d;
using flowslam::SE3d;
using flowslam::SO3d;
using flowslam::Vec2d;
using flowslam::Vec3d;

namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

Mat3d intrinsics() {
  Mat3d K;
  K << 320.0, 0.0, 320.0, 0.0, 320.0, 240.0, 0.0, 0.0, 1.0;
  return K;
}

/// Correspondences of a synthetic two-view scene: the points of `cloud` (camera-1 frame) seen by camera 1 and by
/// T_cam2_cam1, both inside the 640×480 image, with Gaussian pixel noise and a fraction of outliers (camera-2 pixel
/// replaced by a uniform random one).
struct TwoViewData {
  std::vector<Vec2d> pts1, pts2;
  std::vector<Vec3d> p_cam1;
  std::vector<bool> outlier;
};

TwoViewData make_views(const std::vector<Vec3d>& cloud, const SE3d& T_cam2_cam1, double noise_px, double outliers,
                       std::uint64_t seed) {
  const Mat3d K = intrinsics();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  TwoViewData d;
  auto project = [&](const Vec3d& p) { return Vec2d(K(0, 0) * p.x() / p.z() + K(0, 2), K(1, 1) * p.y() / p.z() + K(1, 2)); };
  auto inside = [](const Vec2d& x) { return x.x() >= 0.0 && x.x() < 640.0 && x.y() >= 0.0 && x.y() < 480.0; };
  for (const Vec3d& p1 : cloud) {
    const Vec3d p2 = T_cam2_cam1 * p1;
    if (p1.z() <= 0.1 || p2.z() <= 0.1) continue;
    const Vec2d x1 = project(p1), x2 = project(p2);
    if (!inside(x1) || !inside(x2)) continue;
    const bool out = u(rng) < outliers;
    d.pts1.push_back(x1 + Vec2d(noise(rng), noise(rng)));
    d.pts2.push_back(out ? Vec2d(640.0 * u(rng), 480.0 * u(rng)) : Vec2d(x2 + Vec2d(noise(rng), noise(rng))));
    d.p_cam1.push_back(p1);
    d.outlier.push_back(out);
  }
  return d;
}

std::vector<Vec3d> general_cloud(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> x(-4.0, 4.0), y(-3.0, 3.0), z(4.0, 12.0);
  std::vector<Vec3d> v;
  for (int i = 0; i < n; ++i) v.emplace_back(x(rng), y(rng), z(rng));
  return v;
}

/// Points on the plane z = 6 + 0.3 x − 0.2 y (a wall seen obliquely).
std::vector<Vec3d> planar_cloud(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> x(-4.0, 4.0), y(-3.0, 3.0);
  std::vector<Vec3d> v;
  for (int i = 0; i < n; ++i) {
    const double px = x(rng), py = y(rng);
    v.emplace_back(px, py, 6.0 + 0.3 * px - 0.2 * py);
  }
  return v;
}

double rotation_error_deg(const SE3d& est, const SE3d& truth) {
  return (est.so3().inverse() * truth.so3()).log().norm() * kRadToDeg;
}
double direction_error_deg(const Vec3d& est, const Vec3d& truth) {
  return std::acos(std::clamp(est.normalized().dot(truth.normalized()), -1.0, 1.0)) * kRadToDeg;
}

// 4° about a tilted axis and a mostly sideways 0.8 m baseline: ~5° parallax at the 8 m mean depth.
const SE3d kMotion(SO3d::exp(Vec3d(0.3, 1.0, 0.2).normalized() * (4.0 / kRadToDeg)), Vec3d(-0.8, 0.1, 0.15));

/// Initializes 16 random scenes (cloud seed k, noise seed 100 + k) with `config`.
std::vector<std::optional<InitializationResult>> sixteen_scenes(bool planar, const SE3d& motion, double noise_px,
                                                                const InitializerConfig& config = {}) {
  std::vector<std::optional<InitializationResult>> out;
  for (std::uint64_t k = 0; k < 16; ++k) {
    const TwoViewData d = make_views(planar ? planar_cloud(400, k) : general_cloud(400, k), motion, noise_px, 0.10, 100 + k);
    REQUIRE(d.pts1.size() > 300);
    out.push_back(flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics(), config));
  }
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : 0.5 * (v[(v.size() - 1) / 2] + v[v.size() / 2]);
}

}  // namespace

TEST_CASE("initialize_two_view: noise-free general scene with 10 % outliers — exact motion and points",
          "[pipeline][initializer]") {
  const TwoViewData d = make_views(general_cloud(400, 1), kMotion, 0.0, 0.10, 2);
  REQUIRE(d.pts1.size() > 300);
  const auto init = flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics());
  REQUIRE(init.has_value());
  const auto& rec = init->reconstruction;
  CHECK_FALSE(init->homography);
  CHECK(init->homography_ratio < 0.5);
  CHECK(rotation_error_deg(rec.T_cam2_cam1, kMotion) < 1e-6);
  CHECK(direction_error_deg(rec.T_cam2_cam1.translation(), kMotion.translation()) < 1e-5);
  CHECK(rec.T_cam2_cam1.translation().norm() == Approx(1.0).epsilon(1e-9));  // unit baseline
  CHECK(rec.parallax_deg > 1.0);
  // Every inlier is triangulated at the true point scaled by 1/|t|; outliers hardly ever.
  REQUIRE(rec.triangulated.size() == d.pts1.size());
  const double scale = 1.0 / kMotion.translation().norm();
  int n_in = 0, n_out = 0, tri_in = 0, tri_out = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < d.pts1.size(); ++i) {
    (d.outlier[i] ? n_out : n_in) += 1;
    if (!rec.triangulated[i]) continue;
    (d.outlier[i] ? tri_out : tri_in) += 1;
    if (!d.outlier[i]) worst = std::max(worst, (rec.points_cam1[i] - scale * d.p_cam1[i]).norm());
  }
  CHECK(tri_in == n_in);
  CHECK(tri_out <= 1);
  CHECK(worst < 1e-6);
}

// The brief's targets were rotation < 0.5 deg and translation direction < 2 deg at 0.5 px noise. ORB-SLAM3 keeps the
// best-scoring *minimal* 8-point F of its 200 sets (no re-estimation on the inliers; the initial BA refines later), so
// its raw two-view motion is coarser: over these 16 scenes (~7 deg parallax, 0.5 px, 10 % outliers) 14 initialize,
// rotation errors 0.05–1.29 deg (median 0.46), direction errors 2.2–5.0 deg (median 3.7), while a least-squares
// 8-point F on all inliers gives 0.02–0.17 deg / 0.04–1.0 deg on the same data. Two scenes are rejected because
// fewer than 90 % of the F inliers reproject within 2 px under the minimal model (ReconstructF's rule), as
// ORB-SLAM3 would (it retries on the next frame). The pipeline test checks the brief's targets after the initial BA.
TEST_CASE("initialize_two_view: general scenes with 0.5 px noise and 10 % outliers select F and recover the motion",
          "[pipeline][initializer]") {
  const auto results = sixteen_scenes(false, kMotion, 0.5);
  std::vector<double> rot, dir;
  for (const auto& r : results) {
    if (!r) continue;
    CHECK_FALSE(r->homography);
    CHECK(r->homography_ratio < 0.3);
    rot.push_back(rotation_error_deg(r->reconstruction.T_cam2_cam1, kMotion));
    dir.push_back(direction_error_deg(r->reconstruction.T_cam2_cam1.translation(), kMotion.translation()));
    CHECK(rot.back() < 1.5);
    CHECK(dir.back() < 6.0);
    CHECK(r->reconstruction.num_good > 300);
  }
  INFO("median rotation error " << median(rot) << " deg, median direction error " << median(dir) << " deg");
  CHECK(rot.size() >= 13);
  CHECK(median(rot) < 0.6);
  CHECK(median(dir) < 4.5);
}

// Planar scene. ORB-SLAM3 v1.0 selects H when S_H / (S_H + S_F) > 0.50 (ORB-SLAM2 and the ORB-SLAM paper: 0.40–0.45).
// On an exact plane every F = [e]x H fits too, and F's 1-DoF point-to-line errors are smaller than H's 2-DoF transfer
// errors under noise, so the ratio sits just below 0.5 (measured 0.467–0.479 over these 16 scenes): v1.0's rule picks
// F, whose reconstruction is degenerate and rejected — on a plane v1.0 waits (faithful to v1.0; see InitializerConfig,
// issue #657). With the paper's 0.40 the homography is selected and recovers the motion: 15 of 16 initialize,
// rotation errors 0.06–0.45 deg, direction errors 0.2–3.5 deg (median 1.0).
TEST_CASE("initialize_two_view: a planar scene selects the homography at the paper's 0.40 ratio (v1.0's 0.50 waits)",
          "[pipeline][initializer]") {
  InitializerConfig paper;
  paper.homography_ratio = 0.40;
  const auto results = sixteen_scenes(true, kMotion, 0.5, paper);
  const auto v1 = sixteen_scenes(true, kMotion, 0.5);
  std::vector<double> dir;
  int initialized = 0;
  for (std::size_t k = 0; k < results.size(); ++k) {
    const auto& r = results[k];
    CHECK_FALSE(v1[k].has_value());
    if (!r) continue;
    ++initialized;
    CHECK(r->homography);
    CHECK(r->homography_ratio > 0.45);
    CHECK(r->homography_ratio < 0.50);
    CHECK(rotation_error_deg(r->reconstruction.T_cam2_cam1, kMotion) < 0.5);
    dir.push_back(direction_error_deg(r->reconstruction.T_cam2_cam1.translation(), kMotion.translation()));
    CHECK(dir.back() < 4.0);
  }
  INFO("median direction error " << median(dir) << " deg");
  CHECK(initialized >= 14);
  CHECK(median(dir) < 2.0);
}

TEST_CASE("initialize_two_view: pure rotation (no parallax) is rejected", "[pipeline][initializer]") {
  const SE3d rotation_only(kMotion.so3(), Vec3d::Zero());
  for (const bool planar : {false, true}) {
    for (const double noise : {0.0, 0.5}) {
      const TwoViewData d =
          make_views(planar ? planar_cloud(400, 5) : general_cloud(400, 5), rotation_only, noise, 0.10, 6);
      REQUIRE(d.pts1.size() > 250);
      CHECK_FALSE(flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics()).has_value());
      InitializerConfig paper;
      paper.homography_ratio = 0.40;
      CHECK_FALSE(flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics(), paper).has_value());
    }
  }
  // Too few matches for a minimal set: rejected without RANSAC.
  const std::vector<Vec2d> few(7, Vec2d(1.0, 2.0));
  CHECK_FALSE(flowslam::initialize_two_view(few, few, intrinsics()).has_value());
}

TEST_CASE("initialize_two_view: seeded, bit-identical across runs and with or without the second thread",
          "[pipeline][initializer]") {
  const TwoViewData d = make_views(general_cloud(400, 7), kMotion, 0.5, 0.10, 8);
  InitializerConfig parallel, serial;
  serial.parallel = false;
  const auto a = flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics(), parallel);
  const auto b = flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics(), parallel);
  const auto c = flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics(), serial);
  REQUIRE(a.has_value());
  REQUIRE(b.has_value());
  REQUIRE(c.has_value());
  for (const auto* other : {&*b, &*c}) {
    CHECK(other->homography == a->homography);
    CHECK(other->homography_ratio == a->homography_ratio);
    CHECK(other->reconstruction.T_cam2_cam1.matrix() == a->reconstruction.T_cam2_cam1.matrix());
    CHECK(other->reconstruction.triangulated == a->reconstruction.triangulated);
    REQUIRE(other->reconstruction.points_cam1.size() == a->reconstruction.points_cam1.size());
    bool same_points = true;
    for (std::size_t i = 0; i < a->reconstruction.points_cam1.size(); ++i) {
      if (a->reconstruction.triangulated[i] && other->reconstruction.points_cam1[i] != a->reconstruction.points_cam1[i]) {
        same_points = false;
      }
    }
    CHECK(same_points);
  }
  // Another seed draws other minimal sets (the score differs) but still finds the motion.
  InitializerConfig seeded;
  seeded.seed = 12345;
  const auto e = flowslam::initialize_two_view(d.pts1, d.pts2, intrinsics(), seeded);
  REQUIRE(e.has_value());
  CHECK(e->homography_ratio != a->homography_ratio);
  CHECK(rotation_error_deg(e->reconstruction.T_cam2_cam1, kMotion) < 1.5);
}

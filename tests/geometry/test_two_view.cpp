// SPDX-License-Identifier: BSD-3-Clause
// Tests of the two-view estimators, decompositions, scores and ORB-SLAM3-style pose selection.
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/LU>
#include <Eigen/QR>
#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/two_view.hpp"

using namespace flowslam;

namespace {

Mat3d test_K() {
  Mat3d K;
  K << 520.0, 0.0, 321.0, 0.0, 515.0, 243.0, 0.0, 0.0, 1.0;
  return K;
}

Mat3d skew(const Vec3d& v) { return SO3d::hat(v); }

/// A synthetic two-view scene with exact ground truth: camera 1 at the origin, camera 2 moved by about
/// 0.6 m sideways and rotated by ~7°. Points are seen inside both 640 × 480 images.
struct Scene {
  Mat3d K = test_K();
  SE3d T21;                      // T_cam2_cam1
  Vec3d n_cam1 = Vec3d::Zero();  // plane normal (planar scenes)
  double plane_d = 0.0;          // n·X = d
  std::vector<Vec3d> p_cam1;
  std::vector<Vec2d> pts1, pts2;
};

Scene make_scene(bool planar, int n, double noise_px, std::uint32_t seed, double baseline = 0.6) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 640.0), v(0.0, 480.0), depth(3.0, 8.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  Scene s;
  const SO3d R21 = SO3d::exp(Vec3d(0.05, -0.1, 0.03));
  const Vec3d c2_cam1 = Vec3d(1.0, 0.15, 0.08).normalized() * baseline;
  s.T21 = SE3d(R21, Vec3d(-(R21 * c2_cam1)));
  // An oblique plane (45°, like a floor seen ahead): a near-frontal one leaves Faugeras' second solution
  // with > 75 % of the points in front, which ORB-SLAM3's ReconstructH rightly rejects as ambiguous.
  s.n_cam1 = Vec3d(0.0, -1.0, 1.0).normalized();
  s.plane_d = 4.0;
  const Mat3d Kinv = s.K.inverse();
  while (static_cast<int>(s.p_cam1.size()) < n) {
    const Vec3d ray = Kinv * Vec3d(u(rng), v(rng), 1.0);
    const Vec3d p1 = planar ? Vec3d(ray * (s.plane_d / s.n_cam1.dot(ray))) : Vec3d(ray * depth(rng));
    const Vec3d p2 = s.T21 * p1;
    if (p2.z() <= 0.0) continue;
    const Vec3d q2 = s.K * p2;
    const Vec2d x2 = q2.head<2>() / q2.z();
    if (x2.x() < 0.0 || x2.x() > 640.0 || x2.y() < 0.0 || x2.y() > 480.0) continue;
    const Vec3d q1 = s.K * p1;
    s.p_cam1.push_back(p1);
    s.pts1.push_back(q1.head<2>() / q1.z() + Vec2d(noise(rng), noise(rng)));
    s.pts2.push_back(x2 + Vec2d(noise(rng), noise(rng)));
  }
  return s;
}

Mat3d true_F(const Scene& s) {
  const Mat3d Kinv = s.K.inverse();
  return Kinv.transpose() * skew(s.T21.translation()) * s.T21.rotation_matrix() * Kinv;
}
Mat3d true_H(const Scene& s) {
  return s.K * (s.T21.rotation_matrix() + s.T21.translation() * s.n_cam1.transpose() / s.plane_d) * s.K.inverse();
}

/// Distance between two matrices up to scale and sign.
double projective_distance(const Mat3d& A, const Mat3d& B) {
  const Mat3d a = A / A.norm(), b = B / B.norm();
  return std::min((a - b).norm(), (a + b).norm());
}

double rotation_angle_deg(const Mat3d& A, const Mat3d& B) {
  return SO3d::from_matrix(A.transpose() * B).log().norm() * 180.0 / M_PI;
}
double direction_angle_deg(const Vec3d& a, const Vec3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

}  // namespace

// ---- estimators -----------------------------------------------------------------------------------------
TEST_CASE("normalized 8-point F is exact on noise-free data and has rank 2", "[geometry][two_view]") {
  const Scene s = make_scene(false, 200, 0.0, 1);
  for (const std::size_t n : {std::size_t(8), std::size_t(9), std::size_t(200)}) {
    const auto F = compute_fundamental(std::span(s.pts1).first(n), std::span(s.pts2).first(n));
    REQUIRE(F.has_value());
    CHECK(F->norm() == Approx(1.0));
    CHECK(projective_distance(*F, true_F(s)) < 1e-7);
    const Eigen::JacobiSVD<Mat3d> svd(*F);
    CHECK(svd.singularValues()[2] < 1e-12 * svd.singularValues()[0]);
    // Every correspondence satisfies the epipolar constraint (distance to the line, in px).
    for (std::size_t i = 0; i < s.pts1.size(); ++i) {
      const Vec3d l2 = *F * Vec3d(s.pts1[i].x(), s.pts1[i].y(), 1.0);
      CHECK(std::abs(l2.dot(Vec3d(s.pts2[i].x(), s.pts2[i].y(), 1.0))) / l2.head<2>().norm() < 1e-6);
    }
  }
  CHECK_FALSE(compute_fundamental(std::span(s.pts1).first(7), std::span(s.pts2).first(7)).has_value());
  const std::vector<Vec2d> same(10, Vec2d(1.0, 2.0));
  CHECK_FALSE(compute_fundamental(same, same).has_value());
}

TEST_CASE("normalized 8-point F tolerates pixel noise", "[geometry][two_view]") {
  const Scene s = make_scene(false, 300, 0.5, 2);
  const auto F = compute_fundamental(s.pts1, s.pts2);
  REQUIRE(F.has_value());
  const Eigen::JacobiSVD<Mat3d> svd(*F);
  CHECK(svd.singularValues()[2] < 1e-12 * svd.singularValues()[0]);
  const ModelScore score = score_fundamental(*F, s.pts1, s.pts2);
  CHECK(score.num_inliers > 280);  // χ²₁ 95 % gate at σ = 1 px on 0.5 px noise
}

TEST_CASE("normalized DLT homography is exact on a noise-free plane", "[geometry][two_view]") {
  const Scene s = make_scene(true, 100, 0.0, 3);
  for (const std::size_t n : {std::size_t(4), std::size_t(5), std::size_t(8), std::size_t(100)}) {
    const auto H = compute_homography(std::span(s.pts1).first(n), std::span(s.pts2).first(n));
    REQUIRE(H.has_value());
    CHECK(H->norm() == Approx(1.0));
    CHECK(projective_distance(*H, true_H(s)) < 1e-8);
    for (std::size_t i = 0; i < s.pts1.size(); ++i) {
      const Vec3d q = *H * Vec3d(s.pts1[i].x(), s.pts1[i].y(), 1.0);
      CHECK((q.head<2>() / q.z() - s.pts2[i]).norm() < 1e-6);
    }
  }
  CHECK_FALSE(compute_homography(std::span(s.pts1).first(3), std::span(s.pts2).first(3)).has_value());
}

// ---- decompositions ---------------------------------------------------------------------------------------
TEST_CASE("decompose_essential gives the four motions, one of them the truth", "[geometry][two_view]") {
  const Scene s = make_scene(false, 10, 0.0, 4);
  const Mat3d E = skew(s.T21.translation()) * s.T21.rotation_matrix();
  const auto motions = decompose_essential(E);
  int matches = 0;
  for (const SE3d& T : motions) {
    const Mat3d R = T.rotation_matrix();
    CHECK(R.determinant() == Approx(1.0));
    CHECK(T.translation().norm() == Approx(1.0));
    CHECK(projective_distance(skew(T.translation()) * R, E) < 1e-12);
    if (rotation_angle_deg(R, s.T21.rotation_matrix()) < 1e-9 &&
        direction_angle_deg(T.translation(), s.T21.translation()) < 1e-9)
      ++matches;
  }
  CHECK(matches == 1);
  // ORB-SLAM3's order: (R1, t), (R2, t), (R1, −t), (R2, −t).
  CHECK((motions[0].rotation_matrix() - motions[2].rotation_matrix()).norm() < 1e-12);
  CHECK((motions[1].rotation_matrix() - motions[3].rotation_matrix()).norm() < 1e-12);
  CHECK((motions[0].translation() + motions[2].translation()).norm() < 1e-12);
  CHECK((motions[0].translation() - motions[1].translation()).norm() < 1e-12);
}

TEST_CASE("decompose_homography (Faugeras) contains the truth and OpenCV's solutions", "[geometry][two_view]") {
  const Scene s = make_scene(true, 10, 0.0, 5);
  const Mat3d K = s.K;
  const Mat3d A = K.inverse() * true_H(s) * K;
  for (const double scale : {1.0, -3.0}) {  // H is defined up to scale, sign included
    const auto motions = decompose_homography(scale * true_H(s), K);
    REQUIRE(motions.has_value());
    int matches = 0;
    for (const HomographyMotion& m : *motions) {
      const Mat3d R = m.T_cam2_cam1.rotation_matrix();
      const Vec3d t = m.T_cam2_cam1.translation();
      CHECK(R.determinant() == Approx(1.0));
      CHECK(t.norm() == Approx(1.0));
      CHECK(m.n_cam1.norm() == Approx(1.0));
      // A = λ (R + t nᵀ / d) with d > 0: solve the 9 × 2 least-squares problem for (λ, λ/d).
      Eigen::Matrix<double, 9, 2> M;
      const Mat3d tn = t * m.n_cam1.transpose();
      M.col(0) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(R.data());
      M.col(1) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(tn.data());
      const Eigen::Matrix<double, 9, 1> a = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(A.data());
      const Vec2d coef = M.colPivHouseholderQr().solve(a);
      CHECK((M * coef - a).norm() < 1e-9 * a.norm());
      CHECK(coef[1] / coef[0] > 0.0);
      if (rotation_angle_deg(R, s.T21.rotation_matrix()) < 1e-7 &&
          direction_angle_deg(t, s.T21.translation()) < 1e-7 && (m.n_cam1 - s.n_cam1).norm() < 1e-9)
        ++matches;
    }
    CHECK(matches == 1);

    // cv::decomposeHomographyMat (Malis & Vargas) returns four of the eight.
    cv::Mat H_cv(3, 3, CV_64F), K_cv(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        H_cv.at<double>(r, c) = scale * true_H(s)(r, c);
        K_cv.at<double>(r, c) = K(r, c);
      }
    std::vector<cv::Mat> Rs, ts, ns;
    const int n_cv = cv::decomposeHomographyMat(H_cv, K_cv, Rs, ts, ns);
    REQUIRE(n_cv == 4);
    for (int k = 0; k < n_cv; ++k) {
      Mat3d R_cv;
      Vec3d t_cv, n_cv_vec;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) R_cv(r, c) = Rs[k].at<double>(r, c);
        t_cv[r] = ts[k].at<double>(r);
        n_cv_vec[r] = ns[k].at<double>(r);
      }
      bool found = false;
      for (const HomographyMotion& m : *motions)
        found = found || (rotation_angle_deg(m.T_cam2_cam1.rotation_matrix(), R_cv) < 1e-6 &&
                          direction_angle_deg(m.T_cam2_cam1.translation(), t_cv) < 1e-6 &&
                          (m.n_cam1 - n_cv_vec.normalized()).norm() < 1e-8);
      CHECK(found);
    }
  }
}

TEST_CASE("decompose_homography rejects a pure rotation", "[geometry][two_view]") {
  const Mat3d K = test_K();
  const Mat3d H = K * SO3d::exp(Vec3d(0.1, 0.2, -0.05)).matrix() * K.inverse();
  CHECK_FALSE(decompose_homography(H, K).has_value());
}

// ---- scores ---------------------------------------------------------------------------------------------
TEST_CASE("score_homography follows ORB-SLAM3's symmetric transfer rule", "[geometry][two_view]") {
  Scene s = make_scene(true, 60, 0.0, 6);
  const Mat3d H = true_H(s);
  const ModelScore exact = score_homography(H, s.pts1, s.pts2);
  CHECK(exact.num_inliers == 60);
  CHECK(exact.score == Approx(2.0 * kChi2TwoDof95 * 60).epsilon(1e-9));
  // Shifting x2 by δ px changes the image-2 error to δ exactly; the image-1 error is the transferred shift.
  const auto contribution = [&](std::size_t i, const Vec2d& x2) {
    const Vec3d a = H.inverse() * Vec3d(x2.x(), x2.y(), 1.0);
    const double chi2_1 = (s.pts1[i] - a.head<2>() / a.z()).squaredNorm();
    const double chi2_2 = (x2 - s.pts2[i]).squaredNorm();
    return std::pair(chi2_1, chi2_2);
  };
  const Vec2d small = s.pts2[0] + Vec2d(1.5, 0.0), large = s.pts2[1] + Vec2d(0.0, 3.0);
  const auto [c1_small, c2_small] = contribution(0, small);
  const auto [c1_large, c2_large] = contribution(1, large);
  REQUIRE(c1_small < kChi2TwoDof95);
  REQUIRE(c1_large > kChi2TwoDof95);  // the plane maps 3 px in image 2 to more than 2.45 px in image 1
  std::vector<Vec2d> pts2 = s.pts2;
  pts2[0] = small;
  pts2[1] = large;
  const ModelScore shifted = score_homography(H, s.pts1, pts2);
  CHECK(shifted.inliers[0]);
  CHECK_FALSE(shifted.inliers[1]);
  CHECK(shifted.num_inliers == 59);
  CHECK(shifted.score == Approx(2.0 * kChi2TwoDof95 * 58 + (2.0 * kChi2TwoDof95 - c1_small - c2_small)).epsilon(1e-9));
  // σ scales the test: with σ = 2 px the 3 px shift passes in image 2 (χ² = 9/4).
  const ModelScore loose = score_homography(H, s.pts1, pts2, 2.0);
  CHECK(loose.score > shifted.score);
  CHECK(loose.num_inliers >= 59);
}

TEST_CASE("score_fundamental follows ORB-SLAM3's point-to-line rule", "[geometry][two_view]") {
  const Scene s = make_scene(false, 50, 0.0, 7);
  const Mat3d F = true_F(s);
  const ModelScore exact = score_fundamental(F, s.pts1, s.pts2);
  CHECK(exact.num_inliers == 50);
  CHECK(exact.score == Approx(2.0 * kChi2TwoDof95 * 50).epsilon(1e-9));
  // Moving x2 along its epipolar line keeps both distances at zero; across it, the image-2 distance is exact.
  const Vec3d l2 = F * Vec3d(s.pts1[0].x(), s.pts1[0].y(), 1.0);
  const Vec2d normal = l2.head<2>().normalized(), along(-normal.y(), normal.x());
  std::vector<Vec2d> pts2 = s.pts2;
  pts2[0] += 20.0 * along;
  pts2[1] = s.pts2[1] + 1.5 * (F * Vec3d(s.pts1[1].x(), s.pts1[1].y(), 1.0)).head<2>().normalized();  // χ² 2.25
  pts2[2] = s.pts2[2] + 2.5 * (F * Vec3d(s.pts1[2].x(), s.pts1[2].y(), 1.0)).head<2>().normalized();  // χ² 6.25
  const ModelScore moved = score_fundamental(F, s.pts1, pts2);
  CHECK(moved.inliers[0]);
  CHECK(moved.inliers[1]);
  CHECK_FALSE(moved.inliers[2]);
  CHECK(moved.num_inliers == 49);
  const ModelScore only0 = score_fundamental(F, std::span(s.pts1).first(1), std::span(pts2).first(1));
  CHECK(only0.score == Approx(2.0 * kChi2TwoDof95).epsilon(1e-9));
  const ModelScore only1 = score_fundamental(F, std::span(s.pts1).subspan(1, 1), std::span(pts2).subspan(1, 1));
  CHECK(only1.score < 2.0 * kChi2TwoDof95 - 2.25 + 1e-9);
  CHECK(only1.score > kChi2TwoDof95 - 2.25);
}

// ---- reconstruction ---------------------------------------------------------------------------------------
TEST_CASE("reconstruct_from_fundamental recovers R exactly and t up to scale", "[geometry][two_view]") {
  const Scene s = make_scene(false, 200, 0.0, 8);
  const auto F = compute_fundamental(s.pts1, s.pts2);
  REQUIRE(F.has_value());
  const auto rec = reconstruct_from_fundamental(*F, s.K, s.pts1, s.pts2, {});
  REQUIRE(rec.has_value());
  CHECK(rotation_angle_deg(rec->T_cam2_cam1.rotation_matrix(), s.T21.rotation_matrix()) < 1e-6);
  CHECK(direction_angle_deg(rec->T_cam2_cam1.translation(), s.T21.translation()) < 1e-6);
  CHECK(rec->T_cam2_cam1.translation().norm() == Approx(1.0));
  CHECK(rec->num_good == 200);
  CHECK(rec->parallax_deg > 1.0);
  // Points come back at the scale of the unit baseline.
  const double scale = s.T21.translation().norm();
  for (std::size_t i = 0; i < s.p_cam1.size(); ++i) {
    REQUIRE(rec->triangulated[i]);
    CHECK((rec->points_cam1[i] * scale - s.p_cam1[i]).norm() < 1e-6);
  }
  // select_pose_by_cheirality picks the same hypothesis from the four motions.
  const auto motions = decompose_essential(s.K.transpose() * *F * s.K);
  const auto sel = select_pose_by_cheirality(motions, TwoViewModel::fundamental, s.K, s.pts1, s.pts2, {});
  REQUIRE(sel.has_value());
  CHECK(sel->hypothesis == rec->hypothesis);
  const auto check = check_cheirality(motions[static_cast<std::size_t>(sel->hypothesis)], s.K, s.pts1, s.pts2, {}, 4.0);
  CHECK(check.num_good == 200);
  for (std::size_t i = 0; i < 4; ++i)
    if (static_cast<int>(i) != sel->hypothesis)
      CHECK(check_cheirality(motions[i], s.K, s.pts1, s.pts2, {}, 4.0).num_good < 100);
}

TEST_CASE("reconstruct_from_fundamental under noise", "[geometry][two_view]") {
  const Scene s = make_scene(false, 300, 0.7, 9);
  const auto F = compute_fundamental(s.pts1, s.pts2);
  REQUIRE(F.has_value());
  const ModelScore score = score_fundamental(*F, s.pts1, s.pts2);
  const auto rec = reconstruct_from_fundamental(*F, s.K, s.pts1, s.pts2, score.inliers);
  REQUIRE(rec.has_value());
  CHECK(rotation_angle_deg(rec->T_cam2_cam1.rotation_matrix(), s.T21.rotation_matrix()) < 0.3);
  CHECK(direction_angle_deg(rec->T_cam2_cam1.translation(), s.T21.translation()) < 3.0);
  CHECK(rec->num_good >= 0.9 * score.num_inliers);
  // Outlier matches are masked out by the inlier mask and not triangulated.
  std::vector<bool> mask = score.inliers;
  mask[0] = false;
  const auto masked = reconstruct_from_fundamental(*F, s.K, s.pts1, s.pts2, mask);
  REQUIRE(masked.has_value());
  CHECK_FALSE(masked->triangulated[0]);
}

TEST_CASE("reconstruct_from_homography recovers R exactly and t up to scale", "[geometry][two_view]") {
  for (const double noise : {0.0, 0.5}) {
    const Scene s = make_scene(true, 200, noise, 10);
    const auto H = compute_homography(s.pts1, s.pts2);
    REQUIRE(H.has_value());
    const ModelScore score = score_homography(*H, s.pts1, s.pts2);
    const auto rec = reconstruct_from_homography(*H, s.K, s.pts1, s.pts2, score.inliers);
    REQUIRE(rec.has_value());
    const double tol_r = noise == 0.0 ? 1e-6 : 0.3, tol_t = noise == 0.0 ? 1e-6 : 3.0;
    INFO("noise " << noise);
    CHECK(rotation_angle_deg(rec->T_cam2_cam1.rotation_matrix(), s.T21.rotation_matrix()) < tol_r);
    CHECK(direction_angle_deg(rec->T_cam2_cam1.translation(), s.T21.translation()) < tol_t);
    CHECK(rec->hypothesis < 4);  // the d' = +d2 family: both cameras on the same side of the plane
    if (noise == 0.0) {
      const double scale = s.T21.translation().norm();
      for (std::size_t i = 0; i < s.p_cam1.size(); ++i) CHECK((rec->points_cam1[i] * scale - s.p_cam1[i]).norm() < 1e-6);
    }
  }
}

TEST_CASE("two-view reconstruction fails without enough parallax", "[geometry][two_view]") {
  // A 6 cm baseline at 3–8 m: parallaxes of 0.4°–1.1°, so ORB-SLAM3's 51st smallest is below 1°
  // (but above the 0.36° of the cheirality exemption, which keeps the hypotheses distinguishable).
  const Scene s = make_scene(false, 200, 0.0, 11, 0.06);
  const auto F = compute_fundamental(s.pts1, s.pts2);
  REQUIRE(F.has_value());
  CHECK_FALSE(reconstruct_from_fundamental(*F, s.K, s.pts1, s.pts2, {}).has_value());
  const auto motions = decompose_essential(s.K.transpose() * *F * s.K);
  TwoViewConfig lax;
  lax.min_parallax_deg = 0.2;
  CHECK(select_pose_by_cheirality(motions, TwoViewModel::fundamental, s.K, s.pts1, s.pts2, {}, lax).has_value());
  // Too few points for ORB-SLAM3's minTriangulated = 50.
  const Scene few = make_scene(false, 40, 0.0, 12);
  const auto F_few = compute_fundamental(few.pts1, few.pts2);
  REQUIRE(F_few.has_value());
  CHECK_FALSE(reconstruct_from_fundamental(*F_few, few.K, few.pts1, few.pts2, {}).has_value());
}

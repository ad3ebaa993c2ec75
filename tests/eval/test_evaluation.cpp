// SPDX-License-Identifier: BSD-3-Clause
// Association, alignment and error definitions on synthetic trajectories with exact ground truth.
#include <cmath>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/eval/statistics.hpp"
#include "flowslam/geometry/umeyama.hpp"

using namespace flowslam;

namespace {

/// A ground truth on a figure-eight with varying orientation, one pose every `dt_ns`.
Trajectory make_ground_truth(std::size_t n, TimestampNs dt_ns, TimestampNs t0_ns = 1'403'636'580'000'000'000) {
  Trajectory gt;
  for (std::size_t i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * static_cast<double>(i) / static_cast<double>(n);
    const Vec3d p(3.0 * std::sin(a), 1.5 * std::sin(2.0 * a), 0.3 * std::cos(3.0 * a));
    const SO3d R = SO3d::exp(Vec3d(0.2 * std::sin(a), a, 0.1 * std::cos(2.0 * a)));
    gt.poses.emplace_back(R, p);
    gt.stamps_ns.push_back(t0_ns + static_cast<TimestampNs>(i) * dt_ns);
  }
  return gt;
}

/// est = S⁻¹ · gt (a monocular estimate in its own frame and scale), optionally with noise.
Trajectory transform(const Trajectory& gt, const Sim3d& S_gt_est, double noise = 0.0, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  Trajectory est = gt;
  const Sim3d S_est_gt = S_gt_est.inverse();
  for (auto& T : est.poses) {
    const Vec3d p = S_est_gt * T.translation() + noise * Vec3d(n01(rng), n01(rng), n01(rng));
    T = SE3d(S_est_gt.so3() * T.so3(), p);
  }
  return est;
}

const Sim3d kS(0.37, SO3d::exp(Vec3d(0.3, -1.2, 2.0)), Vec3d(4.0, -2.0, 0.5));

}  // namespace

TEST_CASE("Umeyama recovers an exact similarity and reports degenerate data", "[eval][umeyama]") {
  Eigen::Matrix3Xd src = Eigen::Matrix3Xd::Random(3, 50);
  Eigen::Matrix3Xd dst(3, 50);
  for (int i = 0; i < 50; ++i) dst.col(i) = kS * Vec3d(src.col(i));
  const auto r = umeyama_alignment(src, dst, true);
  REQUIRE(r);
  CHECK(r.T_target_source->scale() == Approx(0.37).epsilon(1e-12));
  CHECK((r.T_target_source->so3().matrix() - kS.so3().matrix()).norm() < 1e-12);
  CHECK((r.T_target_source->translation() - kS.translation()).norm() < 1e-12);

  const auto rigid = umeyama_alignment(src, dst, false);
  REQUIRE(rigid);
  CHECK(rigid.T_target_source->scale() == 1.0);

  Eigen::Matrix3Xd line(3, 10);
  for (int i = 0; i < 10; ++i) line.col(i) = Vec3d(1.0, 2.0, 3.0) * i;
  const auto degenerate = umeyama_alignment(line, line, true);
  REQUIRE_FALSE(degenerate);
  REQUIRE(degenerate.failure == AlignmentFailure::degenerate);
  REQUIRE(umeyama_alignment(src.leftCols(2), dst.leftCols(2), true).failure == AlignmentFailure::too_few_points);
}

TEST_CASE("Umeyama's reflection fix keeps a proper rotation", "[eval][umeyama]") {
  // A mirrored point set: the unconstrained orthogonal fit would be a reflection (det = −1).
  Eigen::Matrix3Xd src = Eigen::Matrix3Xd::Random(3, 30);
  Eigen::Matrix3Xd dst = src;
  dst.row(2) *= -1.0;
  const auto r = umeyama_alignment(src, dst, true);
  REQUIRE(r);
  CHECK(r.T_target_source->so3().matrix().determinant() == Approx(1.0).epsilon(1e-12));
}

TEST_CASE("an exactly transformed estimate has zero error and the right scale", "[eval]") {
  const Trajectory gt = make_ground_truth(400, 50'000'000);
  const Trajectory est = transform(gt, kS);
  EvaluationConfig cfg;
  const auto r = evaluate_trajectory(gt, est, cfg);
  CHECK(r.n_matched == 400);
  CHECK(r.coverage == 1.0);
  CHECK(r.scale == Approx(0.37).epsilon(1e-10));
  CHECK(r.ate_t.rmse < 1e-9);
  CHECK(r.ate_r_deg.rmse < 1e-7);
  CHECK(r.ate_r_fitted_deg.rmse < 1e-7);
  CHECK(r.rpe_r_1frame_deg.rmse < 1e-7);
  for (const auto& rel : r.relative) CHECK(rel.trans.median < 1e-9);

  // SE(3) cannot absorb the scale: the error is large.
  cfg.alignment.method = AlignmentMethod::se3;
  CHECK(evaluate_trajectory(gt, est, cfg).ate_t.rmse > 0.5);
}

TEST_CASE("noise gives the expected ATE_T magnitude", "[eval]") {
  const Trajectory gt = make_ground_truth(2000, 10'000'000);
  const double sigma = 0.01;  // per axis, in estimate units; GT units = sigma · s
  const Trajectory est = transform(gt, Sim3d(), sigma, 7);
  const auto r = evaluate_trajectory(gt, est, EvaluationConfig{});
  // E‖n‖² = 3σ² for isotropic noise (alignment removes a few degrees of freedom only).
  CHECK(r.ate_t.rmse == Approx(std::sqrt(3.0) * sigma).epsilon(0.05));
}

TEST_CASE("orientation-fitted ATE_R removes a roll that position alignment cannot see", "[eval]") {
  // A straight path: every position lies on the x axis, so Umeyama's rotation about x is arbitrary.
  Trajectory gt;
  for (int i = 0; i < 100; ++i) {
    gt.poses.emplace_back(SO3d::exp(Vec3d(0.0, 0.05 * std::sin(0.1 * i), 0.0)), Vec3d(0.1 * i, 1e-4 * std::sin(i), 0.0));
    gt.stamps_ns.push_back(i * 100'000'000LL);
  }
  Trajectory est = gt;
  const SO3d roll = SO3d::exp(Vec3d(2.5, 0.0, 0.0));  // a world roll of 143° about the path
  for (auto& T : est.poses) T = SE3d(roll * T.so3(), roll * T.translation());
  const auto r = evaluate_trajectory(gt, est, EvaluationConfig{});
  CHECK(r.ate_t.rmse < 1e-3);
  CHECK(r.ate_r_fitted_deg.rmse < 1e-6);
}

TEST_CASE("rpg association is one-to-one and breaks ties by estimate, then GT index", "[eval][association]") {
  const std::vector<TimestampNs> gt = {0, 10'000'000, 20'000'000, 30'000'000};
  // est[0] is exactly between gt[0] and gt[1]; est[1] wants gt[1] too.
  const std::vector<TimestampNs> est = {5'000'000, 11'000'000, 100'000'000};
  const Association a = associate_rpg(est, gt);
  REQUIRE(a.size() == 2);
  CHECK(a.est_index == std::vector<std::size_t>{0, 1});
  CHECK(a.gt_index == std::vector<std::size_t>{0, 1});  // (1 ms, est 1, gt 1) first, then (5 ms, est 0, gt 0)
  // strict < 0.02 s
  CHECK(associate_rpg(std::vector<TimestampNs>{20'000'000}, std::vector<TimestampNs>{0}).size() == 0);
  CHECK(associate_rpg(std::vector<TimestampNs>{19'999'999}, std::vector<TimestampNs>{0}).size() == 1);
}

TEST_CASE("evo association is nearest-neighbour from the shorter side and not one-to-one", "[eval][association]") {
  const std::vector<TimestampNs> gt = {0, 100'000'000};
  const std::vector<TimestampNs> est = {1'000'000, 2'000'000, 99'000'000};
  // gt is shorter: each gt stamp takes its nearest estimate.
  Association a = associate_evo(est, gt);
  CHECK(a.gt_index == std::vector<std::size_t>{0, 1});
  CHECK(a.est_index == std::vector<std::size_t>{0, 2});
  // est shorter: two estimates may take the same GT stamp; ≤ 0.01 s inclusive.
  const std::vector<TimestampNs> gt2 = {0, 3'000'000, 50'000'000};
  const std::vector<TimestampNs> est2 = {1'000'000, 2'000'000};
  a = associate_evo(est2, gt2);
  CHECK(a.gt_index == std::vector<std::size_t>{0, 1});
  const std::vector<TimestampNs> est3 = {1'500'000, 60'000'000};
  a = associate_evo(est3, gt2);
  CHECK(a.gt_index == std::vector<std::size_t>{0, 2});  // tie at 1.5 ms goes to the earlier GT stamp
  CHECK(associate_evo(std::vector<TimestampNs>{10'000'001}, std::vector<TimestampNs>{0}).size() == 0);
  CHECK(associate_evo(std::vector<TimestampNs>{10'000'000}, std::vector<TimestampNs>{0}).size() == 1);
}

TEST_CASE("row association needs equal counts", "[eval][association]") {
  REQUIRE_THROWS_WITH(associate_by_row(3, 4), Catch::Contains("3 estimated and 4 ground-truth"));
  REQUIRE(associate_by_row(5, 5).size() == 5);
}

TEST_CASE("an evaluation range restricts the ground truth and reports coverage", "[eval][range]") {
  const Trajectory gt = make_ground_truth(200, 100'000'000);
  Trajectory est = transform(gt, kS);
  est.poses.resize(150);  // the estimate stops at 75 %
  est.stamps_ns.resize(150);
  EvaluationConfig cfg;
  auto r = evaluate_trajectory(gt, est, cfg);
  CHECK(r.coverage == Approx(0.75));
  cfg.end = RangeBound::parse("75%");
  r = evaluate_trajectory(gt, est, cfg);
  CHECK(r.n_gt == 150);
  CHECK(r.coverage == 1.0);
  cfg.start = RangeBound::parse("5.0s");
  cfg.end = RangeBound::parse("100");
  r = evaluate_trajectory(gt, est, cfg);
  CHECK(r.n_gt == 50);
  CHECK(r.n_matched == 50);
  REQUIRE_THROWS_AS(RangeBound::parse("12x"), Error);
  REQUIRE_THROWS_AS(RangeBound::parse("150%"), Error);
  cfg.start = RangeBound::parse("120");
  REQUIRE_THROWS_AS(evaluate_trajectory(gt, est, cfg), Error);
}

TEST_CASE("coverage counts GT poses near an estimate, whatever the two rates", "[eval][range]") {
  std::vector<TimestampNs> gt;
  for (int j = 0; j < 12000; ++j) gt.push_back(j * 5'000'000LL);  // 200 Hz for 60 s
  std::vector<TimestampNs> est;
  for (int i = 0; i < 1200; ++i) {
    const TimestampNs t = i * 50'000'000LL + (i % 3) * 1'000'000LL;  // 20 Hz with jitter
    if (t < 30'000'000'000LL || t >= 36'000'000'000LL) est.push_back(t);  // a 6 s gap
  }
  CHECK(time_coverage(gt, est) == Approx(0.9).margin(0.002));
  // One GT pose per frame: the plain share of frames.
  std::vector<TimestampNs> frames(100), half(50);
  for (int k = 0; k < 100; ++k) frames[k] = k * 100'000'000LL;
  for (int k = 0; k < 50; ++k) half[k] = frames[2 * k];
  CHECK(time_coverage(frames, frames) == 1.0);
  CHECK(time_coverage(frames, std::vector<TimestampNs>(frames.begin(), frames.begin() + 76)) == Approx(0.76));
  CHECK(time_coverage(frames, half) == Approx(0.5));
}

TEST_CASE("degenerate and empty inputs are clear errors", "[eval]") {
  Trajectory gt;
  for (int i = 0; i < 10; ++i) {
    gt.poses.emplace_back(SO3d(), Vec3d(0.1 * i, 0, 0));
    gt.stamps_ns.push_back(i * 100'000'000LL);
  }
  REQUIRE_THROWS_WITH(evaluate_trajectory(gt, gt, EvaluationConfig{}), Catch::Contains("degenerate"));
  Trajectory far = gt;
  for (auto& t : far.stamps_ns) t += 10'000'000'000LL;
  REQUIRE_THROWS_WITH(evaluate_trajectory(gt, far, EvaluationConfig{}), Catch::Contains("no estimated pose"));
}

TEST_CASE("TartanAir's scale is never below Umeyama's", "[eval][umeyama]") {
  const Trajectory gt = make_ground_truth(300, 100'000'000);
  const Trajectory est = transform(gt, kS, 0.05, 3);
  EvaluationConfig cfg;
  const auto u = evaluate_trajectory(gt, est, cfg);
  cfg.alignment.method = AlignmentMethod::tartanair_sim3;
  const auto t = evaluate_trajectory(gt, est, cfg);
  CHECK(t.scale >= u.scale);
  CHECK(t.ate_t.rmse >= u.ate_t.rmse);
}

TEST_CASE("the JSON report carries the promised keys", "[eval]") {
  const Trajectory gt = make_ground_truth(100, 100'000'000);
  const auto r = evaluate_trajectory(gt, transform(gt, kS), EvaluationConfig{});
  const std::string json = to_json(r);
  for (const char* key : {"\"ate_t_rmse\"", "\"ate_r_rmse_deg\"", "\"ate_r_fitted_rmse_deg\"", "\"rpe_r_1frame_rmse_deg\"",
                          "\"scale\"", "\"n_matched\"", "\"coverage\""}) {
    CHECK(json.find(key) != std::string::npos);
  }
  CHECK(to_table(r).find("ATE_T [m]") != std::string::npos);
}

TEST_CASE("ranking_auc is the probability that a higher-side score wins, ties half", "[eval][statistics]") {
  const std::vector<float> right{0.9f, 0.5f}, wrong{0.5f, 0.1f};
  // Pairs: 0.9 > 0.5, 0.9 > 0.1, 0.5 = 0.5 (half), 0.5 > 0.1: 3.5 of 4.
  CHECK(flowslam::ranking_auc(right, wrong) == Approx(0.875));
  CHECK(flowslam::ranking_auc(wrong, right) == Approx(0.125));
  const std::vector<float> low{0.1f, 0.2f, 0.3f}, high{0.7f, 0.8f};
  CHECK(flowslam::ranking_auc(high, low) == Approx(1.0));
  CHECK(flowslam::ranking_auc(low, high) == Approx(0.0));
  const std::vector<float> same{0.4f, 0.4f, 0.4f};
  CHECK(flowslam::ranking_auc(same, std::vector<float>{0.4f}) == Approx(0.5));
  CHECK(std::isnan(flowslam::ranking_auc(std::vector<float>{}, low)));
  CHECK(std::isnan(flowslam::ranking_auc(low, std::vector<float>{})));
  // A random order ranks at about 0.5.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<float> a(2000), b(2000);
  for (float& x : a) x = u(rng);
  for (float& x : b) x = u(rng);
  CHECK(std::abs(flowslam::ranking_auc(a, b) - 0.5) < 0.03);
}

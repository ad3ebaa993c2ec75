// SPDX-License-Identifier: BSD-3-Clause
// A consumer of the installed flowslam package: aligns a scaled, rotated copy of a trajectory back onto it.
#include <cmath>
#include <cstdio>

#include <flowslam/flowslam.hpp>

int main() {
  using namespace flowslam;
  Trajectory gt;
  for (int i = 0; i < 100; ++i) {
    const double a = 0.063 * i;
    gt.poses.emplace_back(SO3d::exp(Vec3d(0.1, a, 0.0)), Vec3d(std::cos(a), std::sin(a), 0.2 * std::sin(3 * a)));
    gt.stamps_ns.push_back(i * 100'000'000LL);
  }
  // The estimate lives in its own frame at its own scale, as a monocular system's output does.
  const Sim3d S_est_gt(0.5, SO3d::exp(Vec3d(0.3, -0.2, 1.0)), Vec3d(1.0, 2.0, 3.0));
  Trajectory est = gt;
  for (auto& T : est.poses) T = SE3d(S_est_gt.so3() * T.so3(), S_est_gt * T.translation());

  const EvaluationReport r = evaluate_trajectory(gt, est, EvaluationConfig{});
  std::printf("flowslam %s: %zu pairs, scale %.6f, ATE_T %.3g m\n", FLOWSLAM_VERSION_STRING, r.n_matched, r.scale,
              r.ate_t.rmse);
  return (std::abs(r.scale - 2.0) < 1e-9 && r.ate_t.rmse < 1e-9) ? 0 : 1;
}

// SPDX-License-Identifier: BSD-3-Clause
// CeresBackend speed: ORB-SLAM3 motion-only BA (4 × 10 iterations) with 100/300/600 matches and 10 % gross
// outliers, and a local-BA-sized bundle adjustment (10 free + 5 fixed keyframes, 2000 points, 10 iterations).
#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <vector>

#include "flowslam/backend/ceres/ceres_backend.hpp"
#include "flowslam/backend/problem.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/se3.hpp"
// Ceres pulls in glog; Google Benchmark does not use CHECK, but keep the include order of the tests.
#include <benchmark/benchmark.h>

namespace {

using namespace flowslam;

/// ORB-SLAM3 Examples/Monocular/EuRoC.yaml.
PinholeRadtan euroc_camera() {
  return PinholeRadtan(752, 480, 458.654, 457.296, 367.215, 248.375,
                       {.k1 = -0.28340811, .k2 = 0.07395907, .p1 = 0.00019359, .p2 = 1.76187114e-05});
}

bool in_image(const PinholeRadtan& camera, const std::optional<Vec2d>& px) {
  return px && px->x() >= 0 && px->y() >= 0 && px->x() < camera.width() && px->y() < camera.height();
}

/// n matches from a known pose, octave σ = 1.2^o, Ω = I/σ², N(0, σ²) noise, 10 % gross outliers (15σ–60σ), and a
/// start ~8 cm / ~3° off, like a constant-velocity prediction.
PoseProblem pose_problem(const PinholeRadtan& camera, int n) {
  std::mt19937 rng(static_cast<unsigned>(n));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const SE3d T_true = SE3d::exp((Vec6d() << 0.3, -0.2, 0.5, 0.1, -0.2, 0.05).finished());
  PoseProblem problem;
  while (static_cast<int>(problem.size()) < n) {
    const Vec3d p_cam = Vec3d(0.7 * u(rng), 0.5 * u(rng), 1.0) * (5.0 + 3.0 * u(rng));
    const auto px = camera.project_checked(p_cam);
    if (!in_image(camera, px)) continue;
    const double sigma = std::pow(1.2, static_cast<int>(rng() % 8));
    Vec2d noise(gauss(rng), gauss(rng));
    if (rng() % 10 == 0) noise = Vec2d(u(rng), u(rng)).normalized() * (37.5 + 22.5 * u(rng));
    problem.add(T_true.inverse() * p_cam, *px + sigma * noise, Vec2d::Constant(1.0 / (sigma * sigma)));
  }
  problem.T_cam_world = T_true * SE3d::exp((Vec6d() << 0.05, -0.04, 0.06, 0.03, -0.04, 0.02).finished());
  return problem;
}

/// 15 keyframes 0.25 m apart along a gently curving path (the first 5 fixed, as the older keyframes that see the
/// local points in ORB-SLAM3's local BA), 2000 points 3–12 m ahead, each tracked over a run of 2–8 consecutive
/// keyframes (≈ 5 observations a point, like ORB-SLAM3's local maps), N(0, σ²) noise with octave weights, 3 %
/// gross outliers; free poses (1 cm, 0.3°) and points (5 cm) perturbed.
BundleProblem local_bundle(const PinholeRadtan& camera, int* num_obs = nullptr) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<SE3d> T_true;
  for (int i = 0; i < 15; ++i) {
    const SE3d T_world_cam(SO3d::exp(Vec3d(0.01 * i, 0.03 * i, 0.0)), Vec3d(0.25 * i, 0.02 * i, 0.05 * i));
    T_true.push_back(T_world_cam.inverse());
  }
  BundleProblem problem;
  for (int i = 0; i < 15; ++i) {
    const bool fixed = i < 5;
    const SE3d T = fixed ? T_true[static_cast<std::size_t>(i)]
                         : T_true[static_cast<std::size_t>(i)] *
                               SE3d::exp((Vec6d() << 0.01 * u(rng), 0.01 * u(rng), 0.01 * u(rng), 0.005 * u(rng),
                                          0.005 * u(rng), 0.005 * u(rng))
                                             .finished());
    problem.add_pose(T, fixed);
  }
  while (problem.points_world.size() < 2000) {
    const Vec3d p(1.75 + 4.0 * u(rng), 2.0 * u(rng), 7.5 + 4.5 * u(rng));
    std::vector<ReprojectionObservation> obs;
    const int first = static_cast<int>(rng() % 15);
    const int last = std::min(14, first + 1 + static_cast<int>(rng() % 7));
    for (int i = first; i <= last; ++i) {
      const auto px = camera.project_checked(T_true[static_cast<std::size_t>(i)] * p);
      if (!in_image(camera, px)) continue;
      const double sigma = std::pow(1.2, static_cast<int>(rng() % 8));
      Vec2d noise(gauss(rng), gauss(rng));
      if (rng() % 33 == 0) noise *= 40.0;
      obs.push_back({.pose = i, .point = 0, .pixel = *px + sigma * noise,
                     .information = Vec2d::Constant(1.0 / (sigma * sigma))});
    }
    if (obs.size() < 2) continue;
    const int j = problem.add_point(p + 0.05 * Vec3d(u(rng), u(rng), u(rng)));
    for (auto& o : obs) {
      o.point = j;
      problem.observations.push_back(o);
    }
  }
  if (num_obs != nullptr) *num_obs = static_cast<int>(problem.observations.size());
  return problem;
}

void BM_OptimizePose(benchmark::State& state) {
  const PinholeRadtan camera = euroc_camera();
  const PoseProblem input = pose_problem(camera, static_cast<int>(state.range(0)));
  const CeresBackend backend;
  int inliers = 0;
  for (auto _ : state) {
    PoseProblem problem = input;
    inliers = backend.optimize_pose(camera, problem);
    benchmark::DoNotOptimize(problem.T_cam_world);
  }
  state.counters["inliers"] = inliers;
}
BENCHMARK(BM_OptimizePose)->Arg(100)->Arg(300)->Arg(600)->Unit(benchmark::kMicrosecond);

void BM_OptimizePoseAnyCamera(benchmark::State& state) {
  const AnyCamera camera(euroc_camera());
  const PoseProblem input = pose_problem(euroc_camera(), static_cast<int>(state.range(0)));
  const CeresBackend backend;
  for (auto _ : state) {
    PoseProblem problem = input;
    benchmark::DoNotOptimize(backend.optimize_pose(camera, problem));
  }
}
BENCHMARK(BM_OptimizePoseAnyCamera)->Arg(300)->Unit(benchmark::kMicrosecond);

void BM_LocalBundle(benchmark::State& state) {
  const PinholeRadtan camera = euroc_camera();
  int num_obs = 0;
  const BundleProblem input = local_bundle(camera, &num_obs);
  const CeresBackend backend;
  BundleConfig config;  // local BA: 10 iterations, Huber √5.991
  BundleResult result;
  for (auto _ : state) {
    BundleProblem problem = input;
    result = backend.bundle_adjust(camera, problem, config);
    benchmark::DoNotOptimize(problem.points_world.data());
  }
  int outliers = 0;
  for (const bool o : result.outlier) outliers += o ? 1 : 0;
  state.counters["observations"] = num_obs;
  state.counters["iterations"] = result.iterations;
  state.counters["outliers"] = outliers;
}
BENCHMARK(BM_LocalBundle)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

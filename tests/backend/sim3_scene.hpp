// SPDX-License-Identifier: BSD-3-Clause
// Test fixture of tests/backend's loop-closing tests: two example cameras and a synthetic keyframe pair related by a
// Sim(3) — matched points with noise, octaves and wrong matches (test_sim3_solver.cpp, test_sim3_alignment.cpp).
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/geometry/sim3.hpp"
#include "flowslam/geometry/sim3_solver.hpp"

namespace flowslam::backend_test {

/// ORB-SLAM3 Examples/Monocular/EuRoC.yaml.
inline PinholeRadtan euroc_camera() {
  return PinholeRadtan(752, 480, 458.654, 457.296, 367.215, 248.375,
                       {.k1 = -0.28340811, .k2 = 0.07395907, .p1 = 0.00019359, .p2 = 1.76187114e-05});
}
/// ORB-SLAM3 Examples/Monocular/TUM-VI.yaml (KannalaBrandt8).
inline KannalaBrandt tumvi_camera() {
  return KannalaBrandt(512, 512, 190.978477, 190.973307, 254.931706, 256.897442,
                       {.k1 = 0.0034823894022493434, .k2 = 0.0007150348452162257, .k3 = -0.0020532361418706202,
                        .k4 = 0.00020293673591811182});
}
template <typename C> C example_camera();
template <> inline PinholeRadtan example_camera<PinholeRadtan>() { return euroc_camera(); }
template <> inline KannalaBrandt example_camera<KannalaBrandt>() { return tumvi_camera(); }

template <typename C> bool in_image(const C& camera, const Vec3d& p_cam, Vec2d* pixel = nullptr) {
  if (!(p_cam.z() > 0.1)) return false;
  const auto u = camera.project_checked(p_cam);
  if (!u || u->x() < 10 || u->y() < 10 || u->x() > camera.width() - 10 || u->y() > camera.height() - 10) return false;
  if (pixel != nullptr) *pixel = *u;
  return true;
}

struct Scene {
  std::vector<Sim3Correspondence> matches;
  std::vector<bool> is_inlier;
};

/// N matches seen by both keyframes: p1 in camera 1 at 2–6 m, p2 = S12⁻¹·p1 in camera 2, each with 3D noise
/// (point_noise × depth per axis) and pixel noise (pixel_noise × σ, octave 0–3); a fraction `outliers` of the
/// matches pair p1 with another point of camera 2 (a wrong match, consistent with its own keypoint).
template <typename C1, typename C2>
Scene make_scene(std::mt19937& rng, const C1& camera1, const C2& camera2, const Sim3d& S12, int n, double outliers,
                 double pixel_noise = 0.3, double point_noise = 0.001, double min_outlier_offset_px = 15.0) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const Sim3d S21 = S12.inverse();
  const auto draw_pair = [&](Vec3d& p1, Vec3d& p2) {
    for (;;) {
      p1 = Vec3d(0.8 * u(rng), 0.6 * u(rng), 1.0) * (4.0 + 2.0 * u(rng));
      p2 = S21 * p1;
      if (in_image(camera1, p1) && in_image(camera2, p2)) return;
    }
  };
  Scene scene;
  const int n_out = static_cast<int>(std::lround(outliers * n));
  for (int k = 0; k < n; ++k) {
    const bool inlier = k >= n_out;
    Vec3d p1, p2;
    draw_pair(p1, p2);
    Sim3Correspondence m;
    const int octave1 = static_cast<int>(rng() % 4), octave2 = static_cast<int>(rng() % 4);
    m.sigma2_1 = std::pow(1.2, 2 * octave1);
    m.sigma2_2 = std::pow(1.2, 2 * octave2);
    if (!inlier) {
      // Re-draw p2 until the wrong match is clearly wrong under the true S12 (≥ min_outlier_offset_px off in image 1).
      for (;;) {
        Vec3d q1, q2;
        draw_pair(q1, q2);
        Vec2d a, b;
        if (in_image(camera1, p1, &a) && in_image(camera1, q1, &b) && (a - b).norm() > min_outlier_offset_px) {
          p2 = q2;
          break;
        }
      }
    }
    Vec2d u1, u2;
    REQUIRE(in_image(camera1, p1, &u1));
    REQUIRE(in_image(camera2, p2, &u2));
    m.pixel1 = u1 + pixel_noise * std::sqrt(m.sigma2_1) * Vec2d(g(rng), g(rng));
    m.pixel2 = u2 + pixel_noise * std::sqrt(m.sigma2_2) * Vec2d(g(rng), g(rng));
    m.p1_cam1 = p1 + point_noise * p1.z() * Vec3d(g(rng), g(rng), g(rng));
    m.p2_cam2 = p2 + point_noise * p2.z() * Vec3d(g(rng), g(rng), g(rng));
    scene.matches.push_back(m);
    scene.is_inlier.push_back(inlier);
  }
  // Shuffle so that the outliers are not the first matches.
  for (int i = n - 1; i > 0; --i) {
    const int j = static_cast<int>(rng() % static_cast<unsigned>(i + 1));
    std::swap(scene.matches[static_cast<std::size_t>(i)], scene.matches[static_cast<std::size_t>(j)]);
    const bool t = scene.is_inlier[static_cast<std::size_t>(i)];
    scene.is_inlier[static_cast<std::size_t>(i)] = scene.is_inlier[static_cast<std::size_t>(j)];
    scene.is_inlier[static_cast<std::size_t>(j)] = t;
  }
  return scene;
}

inline double rotation_error_deg(const Sim3d& a, const Sim3d& b) {
  return (a.so3().inverse() * b.so3()).log().norm() * 180.0 / M_PI;
}

}  // namespace flowslam::backend_test

// SPDX-License-Identifier: BSD-3-Clause
// Tests of sim/: .npy I/O, random numbers, procedural textures and mip-mapping, paths and motions.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <catch2/catch.hpp>

#include "helpers.hpp"
#include "support/temp_dir.hpp"

namespace sim = flowslam::sim;
using flowslam::SE3d;
using flowslam::Vec2d;
using flowslam::Vec3d;

namespace {
std::filesystem::path temp_dir(const std::string& name) { return flowslam::testing::fresh_temp_dir("sim_" + name); }
}  // namespace

TEST_CASE("npy files round-trip with a 64-byte aligned NumPy 1.0 header", "[sim][npy]") {
  const auto dir = temp_dir("npy");
  cv::Mat f(7, 5, CV_32F), f2(4, 3, CV_32FC2), u(6, 2, CV_8U);
  cv::randu(f, -100.0f, 100.0f);
  cv::randu(f2, -3.0f, 3.0f);
  cv::randu(u, 0, 256);
  sim::write_npy(dir / "f.npy", f);
  sim::write_npy(dir / "f2.npy", f2);
  sim::write_npy(dir / "u.npy", u);
  const cv::Mat rf = sim::read_npy(dir / "f.npy"), rf2 = sim::read_npy(dir / "f2.npy"), ru = sim::read_npy(dir / "u.npy");
  CHECK(cv::norm(rf, f, cv::NORM_INF) == 0.0);
  CHECK(rf2.type() == CV_32FC2);
  CHECK(cv::norm(rf2, f2, cv::NORM_INF) == 0.0);
  CHECK(cv::norm(ru, u, cv::NORM_INF) == 0.0);
  // Header: magic, version 1.0, total header length a multiple of 64, dict names shape (4, 3, 2).
  std::ifstream in(dir / "f2.npy", std::ios::binary);
  std::string head(128, '\0');
  in.read(head.data(), 128);
  CHECK(head.substr(1, 5) == "NUMPY");
  const std::size_t hlen = static_cast<unsigned char>(head[8]) | (static_cast<unsigned char>(head[9]) << 8);
  CHECK((10 + hlen) % 64 == 0);
  CHECK(head.find("'shape': (4, 3, 2)") != std::string::npos);
  CHECK(head.find("'descr': '<f4'") != std::string::npos);
  CHECK(std::filesystem::file_size(dir / "f2.npy") == 10 + hlen + 4 * 3 * 2 * 4);
  // 1-D shapes are written as NumPy writes them.
  const std::uint8_t v[3] = {1, 2, 3};
  sim::write_npy_raw(dir / "v.npy", "|u1", {3}, v, 3);
  std::ifstream in2(dir / "v.npy", std::ios::binary);
  std::string h2(64, '\0');
  in2.read(h2.data(), 64);
  CHECK(h2.find("'shape': (3,)") != std::string::npos);
  CHECK_THROWS_AS(sim::read_npy(dir / "missing.npy"), flowslam::Error);
}

TEST_CASE("counter-based random numbers are deterministic and roughly uniform / normal", "[sim][random]") {
  sim::Rng a(7), b(7), c(8);
  double sum = 0, sum2 = 0;
  bool differs = false;
  for (int i = 0; i < 20000; ++i) {
    const double x = a.uniform();
    REQUIRE(x == b.uniform());
    differs |= x != c.uniform();
    const double g = a.normal();
    b.normal();
    sum += g;
    sum2 += g * g;
  }
  CHECK(differs);
  CHECK(std::abs(sum / 20000) < 0.03);
  CHECK(std::abs(sum2 / 20000 - 1.0) < 0.05);
  CHECK(sim::hash_string("easy_00") != sim::hash_string("easy_01"));
  CHECK(sim::hash_coords(1, 2, 3) == sim::hash_coords(1, 2, 3));
  CHECK(sim::hash_coords(1, 2, 3) != sim::hash_coords(1, 3, 2));
}

TEST_CASE("procedural textures are deterministic, in [0,1], tileable and have their intended contrast", "[sim][texture]") {
  using K = sim::TextureKind;
  for (K k : {K::noise, K::stone, K::bricks, K::tiles, K::wood, K::foliage, K::grass, K::concrete, K::blank, K::clouds,
              K::repetitive}) {
    INFO("texture " << sim::to_string(k));
    const cv::Mat t = sim::make_texture(k, 128, 5);
    REQUIRE(t.type() == CV_32F);
    CHECK(cv::norm(t, sim::make_texture(k, 128, 5), cv::NORM_INF) == 0.0);
    CHECK(cv::norm(t, sim::make_texture(k, 128, 6), cv::NORM_INF) > 0.0);
    double lo, hi;
    cv::minMaxLoc(t, &lo, &hi);
    CHECK(lo >= 0.0);
    CHECK(hi <= 1.0);
    // Tileable: the jump across the wrap seam is no larger than the largest jump between two adjacent
    // interior columns (rows) — a seam would stand out above the texture's own edges.
    auto col_jump = [&](int a, int b) { cv::Mat d; cv::absdiff(t.col(a), t.col(b), d); return cv::mean(d)[0]; };
    auto row_jump = [&](int a, int b) { cv::Mat d; cv::absdiff(t.row(a), t.row(b), d); return cv::mean(d)[0]; };
    double max_col = 0, max_row = 0;
    for (int i = 0; i + 1 < 128; ++i) {
      max_col = std::max(max_col, col_jump(i, i + 1));
      max_row = std::max(max_row, row_jump(i, i + 1));
    }
    CHECK(col_jump(127, 0) <= max_col * 1.05 + 1e-6);
    CHECK(row_jump(127, 0) <= max_row * 1.05 + 1e-6);
    cv::Scalar mean, sd;
    cv::meanStdDev(t, mean, sd);
    if (k == K::blank) CHECK(sd[0] < 0.02);
    if (k == K::noise || k == K::stone || k == K::bricks || k == K::foliage) CHECK(sd[0] > 0.05);
  }
  // The repetitive texture repeats every 32 texels (up to its faint noise).
  const cv::Mat r = sim::make_texture(sim::TextureKind::repetitive, 128, 3);
  CHECK(cv::norm(r(cv::Rect(0, 0, 32, 32)), r(cv::Rect(32, 64, 32, 32)), cv::NORM_INF) < 0.05);
}

TEST_CASE("MipTexture: box-filtered chain, exact texel centres, bilinear midpoints, wrap, trilinear blend", "[sim][texture]") {
  cv::Mat img(8, 8, CV_32F);
  for (int r = 0; r < 8; ++r)
    for (int c = 0; c < 8; ++c) img.at<float>(r, c) = static_cast<float>(r * 8 + c) / 64.0f;
  const sim::MipTexture t(img);
  REQUIRE(t.num_levels() == 4);
  CHECK(t.level(3).at<float>(0, 0) == Approx(cv::mean(img)[0]).epsilon(1e-6));
  CHECK(t.level(1).at<float>(0, 0) == Approx((0 + 1 + 8 + 9) / 4.0 / 64.0));
  CHECK(t.sample(2.5f, 3.5f, 0.0f) == Approx(img.at<float>(3, 2)));
  CHECK(t.sample(3.0f, 3.5f, 0.0f) == Approx(0.5 * (img.at<float>(3, 2) + img.at<float>(3, 3))));
  CHECK(t.sample(2.5f + 8.0f, 3.5f - 16.0f, 0.0f) == Approx(img.at<float>(3, 2)));  // wraps
  CHECK(t.sample(1.0f, 1.0f, 1.0f) == Approx(t.level(1).at<float>(0, 0)));
  const float a = t.sample(5.0f, 5.0f, 1.0f), b = t.sample(5.0f, 5.0f, 2.0f);
  CHECK(t.sample(5.0f, 5.0f, 1.25f) == Approx(a + 0.25f * (b - a)));
  CHECK(t.sample(5.0f, 5.0f, 99.0f) == Approx(cv::mean(img)[0]).epsilon(1e-6));
}

TEST_CASE("paths: closed, arc-length parametrised, unit tangents, curvature of the round corners", "[sim][path]") {
  const sim::Path p = sim::Path::rounded_rectangle(Vec2d(1, 2), 10.0, 6.0, 1.0);
  const double expected = 2 * (10 - 2) + 2 * (6 - 2) + 2 * M_PI * 1.0;
  CHECK(p.length() == Approx(expected).epsilon(1e-3));
  CHECK((p.point(0.0) - p.point(p.length())).norm() < 1e-9);
  CHECK((p.point(0.0) - Vec2d(1, -1)).norm() < 1e-9);
  CHECK(p.tangent(0.0).x() == Approx(1.0).margin(1e-6));
  CHECK(p.tangent(3.0, 0.2).norm() == Approx(1.0));
  // In the middle of the first corner (centre (5, 1) relative), curvature = 1 / radius.
  const double s_corner = 4.0 + 0.25 * M_PI;
  CHECK(p.curvature(s_corner, 0.3) == Approx(1.0).epsilon(0.05));
  CHECK(p.curvature(2.0, 0.3) == Approx(0.0).margin(1e-6));
  CHECK(p.distance(Vec2d(1, 2)) == Approx(3.0).epsilon(1e-3));
  sim::Rng rng(3);
  const sim::Path w = sim::Path::wobbly_loop(Vec2d::Zero(), 10, 8, 0.1, rng);
  CHECK(w.length() > 50.0);
  CHECK((w.point(0) - w.point(w.length())).norm() < 1e-9);
}

TEST_CASE("motions: speed along the path, 45°-down racing rig, optical axes, smooth angular rates", "[sim][motion]") {
  const sim::Path p = sim::Path::rounded_rectangle(Vec2d::Zero(), 40.0, 20.0, 4.0);
  sim::MotionParams m;
  m.speed = 2.0;
  m.speed_variation = 0.0;
  m.lateral_amp = m.height_amp = m.yaw_amp_deg = m.pitch_amp_deg = m.roll_amp_deg = 0.0;
  m.height = 1.5;
  const sim::CameraMotion cm(p, m, 1);
  const SE3d a = cm.pose(1.0), b = cm.pose(1.5);
  CHECK((b.translation() - a.translation()).norm() == Approx(1.0).epsilon(1e-3));  // straight first side
  CHECK(a.translation().z() == Approx(1.5));
  // Optical z (forward) along the path tangent (+x), optical y (down) along −z of the scene.
  const flowslam::Mat3d R = a.rotation_matrix();
  CHECK((R.col(2) - Vec3d(1, 0, 0)).norm() < 1e-3);
  CHECK((R.col(1) - Vec3d(0, 0, -1)).norm() < 1e-3);
  CHECK(R.determinant() == Approx(1.0));
  m.pitch_deg = 45.0;
  m.profile = sim::MotionProfile::racing;
  const sim::CameraMotion down(p, m, 1);
  const Vec3d fwd = down.pose(1.0).rotation_matrix().col(2);
  CHECK(fwd.z() == Approx(-std::sqrt(0.5)).epsilon(1e-3));
  // Aggressive motion: rotation changes smoothly (no jumps between 1 ms steps).
  m = sim::MotionParams{};
  m.yaw_amp_deg = 35;
  m.roll_amp_deg = 15;
  m.rot_freq_hz = 0.3;
  const sim::CameraMotion ag(p, m, 9);
  double max_step = 0;
  for (double t = 0; t < 5; t += 0.001) {
    const double ang = (ag.pose(t).so3().inverse() * ag.pose(t + 0.001).so3()).log().norm();
    max_step = std::max(max_step, ang);
  }
  CHECK(max_step < 0.01);  // < 10 rad/s
  CHECK(max_step > 0.0);
}

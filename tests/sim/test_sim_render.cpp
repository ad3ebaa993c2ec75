// SPDX-License-Identifier: BSD-3-Clause
// Tests of sim/ rendering and ground truth: exact depth and visibility on analytic scenes, thread-count
// independence, flow correctness (warp test), occlusion / out-of-view / moving-body masks.
#include <cmath>

#include <catch2/catch.hpp>

#include "helpers.hpp"

namespace sim = flowslam::sim;
using flowslam::Mat3d;
using flowslam::SE3d;
using flowslam::Vec3d;
using simtest::masked_mae;
using simtest::warp_back;

namespace {

/// Camera at `c` looking along scene +y (optical z = +y, optical y = −z): a forward camera.
SE3d looking_along_y(const Vec3d& c) {
  Mat3d R;
  R.col(0) = Vec3d(1, 0, 0);
  R.col(1) = Vec3d(0, 0, -1);
  R.col(2) = Vec3d(0, 1, 0);
  return SE3d(R, c);
}

/// A wall at y = 10 (facing −y), a floor at z = 0, a box in front of the wall.
sim::Scene test_scene(bool with_box) {
  sim::Scene s;
  s.add_texture(sim::make_texture(sim::TextureKind::noise, 128, 1));
  sim::Material m;
  m.texel_m = 0.02;
  const int mat = s.add_material(m);
  // Wall: u = +x, v = +z, normal = x × z = −y (towards a camera at y < 10).
  s.add_quad(sim::make_quad(Vec3d(-20, 10, -5), Vec3d(40, 0, 0), Vec3d(0, 0, 20), mat));
  s.add_quad(sim::make_quad(Vec3d(-20, -5, 0), Vec3d(40, 0, 0), Vec3d(0, 15, 0), mat));  // floor, normal +z
  if (with_box) s.add_box(Vec3d(0, 5, 1.5), Vec3d(0.5, 0.5, 0.5), 0.0, mat, false);
  s.lighting[0].ambient = 1.0;
  s.lighting[1] = s.lighting[0];
  s.bake_lighting();
  return s;
}

}  // namespace

TEST_CASE("renderer: exact z-depth of a wall and a floor, box visibility and ids", "[sim][render]") {
  const sim::Scene scene = test_scene(true);
  const sim::CameraIntrinsics K{64, 48, 32.0, 32.0, 32.0, 24.0};
  sim::Renderer r(scene, K);
  sim::RenderOutput out;
  const Vec3d c(0, 0, 1.5);
  r.render(looking_along_y(c), 0.0, 0, out);
  // Above the horizon (v < cy), away from the box: the wall at z-depth exactly 10.
  CHECK(out.depth.at<float>(2, 3) == Approx(10.0f).epsilon(1e-5));
  CHECK(out.depth.at<float>(2, 60) == Approx(10.0f).epsilon(1e-5));
  // Below the horizon: floor at z-depth h · fy / (v − cy) (until it reaches the wall).
  for (int v : {40, 44, 47}) CHECK(out.depth.at<float>(v, 5) == Approx(1.5 * 32.0 / (v - 24.0)).epsilon(1e-4));
  // The box front face (y = 4.5) covers pixels within ±0.5 m / 4.5 m · f of the centre.
  CHECK(out.depth.at<float>(24, 32) == Approx(4.5f).epsilon(1e-5));
  CHECK(out.object.at<std::uint8_t>(24, 32) == 0);
  const double half_px = 0.5 / 4.5 * 32.0;  // 3.56 px
  CHECK(out.depth.at<float>(24, 32 + 3) == Approx(4.5f).epsilon(1e-5));
  CHECK(out.depth.at<float>(24, 32 + 4) == Approx(10.0f).epsilon(1e-5));
  CHECK(half_px > 3.0);
  // Radiance: textured (not constant), finite, within albedo × light bounds.
  double lo, hi;
  cv::minMaxLoc(out.radiance, &lo, &hi);
  CHECK(lo >= 0.0);
  CHECK(hi <= 1.01);
  CHECK(hi - lo > 0.05);
  // Behind a one-sided wall nothing is drawn: a camera beyond the wall looking at its back sees no wall.
  r.render(looking_along_y(Vec3d(0, 12, 6)), 0.0, 0, out);
  CHECK(out.object.at<std::uint8_t>(5, 32) == sim::kNoObject);
  CHECK(out.depth.at<float>(5, 32) == 0.0f);
}

TEST_CASE("renderer: moving bodies are drawn with their id at their pose for the frame time", "[sim][render]") {
  sim::Scene scene = test_scene(false);
  sim::DynamicBox b;
  b.half_extent = Vec3d(0.5, 0.5, 0.5);
  b.center0 = Vec3d(0, 5, 1.5);
  b.amplitude = Vec3d(2.0, 0, 0);
  b.omega = M_PI / 2;
  scene.dynamics.push_back(b);
  const sim::CameraIntrinsics K{64, 48, 32.0, 32.0, 32.0, 24.0};
  sim::Renderer r(scene, K);
  sim::RenderOutput out;
  r.render(looking_along_y(Vec3d(0, 0, 1.5)), 0.0, 0, out);
  CHECK(out.object.at<std::uint8_t>(24, 32) == 1);
  CHECK(out.depth.at<float>(24, 32) == Approx(4.5f).epsilon(1e-5));
  r.render(looking_along_y(Vec3d(0, 0, 1.5)), 1.0, 0, out);  // moved to x = 2: centre pixel sees the wall
  CHECK(out.object.at<std::uint8_t>(24, 32) == 0);
  CHECK(out.object.at<std::uint8_t>(24, 32 + static_cast<int>(2.0 / 4.5 * 32.0)) == 1);
}

TEST_CASE("renderer output is bit-identical for 1 and 2 threads and across runs", "[sim][render][determinism]") {
  const auto spec = simtest::small(sim::sequence_spec("hard_04"), 160, 120);
  sim::SequenceGenerator a(spec), b(spec);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const sim::SimFrame f1 = a.render(40);
  cv::setNumThreads(std::max(2, threads));
  const sim::SimFrame f2 = b.render(40);
  cv::setNumThreads(threads);
  CHECK(simtest::mat_hash(f1.image) == simtest::mat_hash(f2.image));
  CHECK(simtest::mat_hash(f1.depth) == simtest::mat_hash(f2.depth));
  CHECK(simtest::mat_hash(f1.object) == simtest::mat_hash(f2.object));
  auto other = spec;
  other.seed += 1;
  sim::SequenceGenerator c(other);
  CHECK(simtest::mat_hash(c.render(40).image) != simtest::mat_hash(f1.image));
}

TEST_CASE("GT flow: warping the next frame by the flow reproduces the current one (MAE < 2 gray levels)", "[sim][flow]") {
  // Static scenes, no noise, no blur (the correctness check), at the suites' 640×480.
  for (const char* name : {"easy_00", "easy_02", "easy_03", "hard_01", "hard_05", "indoor_45_medium"}) {
    INFO("sequence " << name);
    auto spec = simtest::clean(simtest::small(sim::sequence_spec(name), 640, 480, 512));
    sim::SequenceGenerator gen(spec);
    for (int i : {20, 61}) {
      const sim::SimFrame a = gen.render(i), b = gen.render(i + 1);
      const sim::FlowGt gt = gen.flow(a, b);
      const double valid = cv::mean(gt.mask)[0];
      CHECK(valid > 0.4);
      const double mae = masked_mae(a.image, warp_back(b.image, gt.flow), gt.mask);
      const double zero_flow = masked_mae(a.image, b.image, gt.mask);
      INFO("frame " << i << " valid " << valid << " warp MAE " << mae << " zero-flow MAE " << zero_flow);
      CHECK(mae < 2.0);
      CHECK(zero_flow > 2.0 * mae);
    }
  }
}

TEST_CASE("GT flow between any two frames: forward-backward consistent, 0 and never NaN where invalid", "[sim][flow]") {
  auto spec = simtest::clean(simtest::small(sim::sequence_spec("easy_01"), 160, 120));
  sim::SequenceGenerator gen(spec);
  const sim::FlowGt f = gen.flow(30, 34), bwd = gen.flow(34, 30);
  const sim::SimFrame a = gen.render(30), b = gen.render(34);
  CHECK(masked_mae(a.image, warp_back(b.image, f.flow), f.mask) < 2.5);
  int n = 0;
  double err = 0;
  for (int v = 0; v < f.mask.rows; ++v)
    for (int u = 0; u < f.mask.cols; ++u) {
      const cv::Vec2f d = f.flow.at<cv::Vec2f>(v, u);
      REQUIRE(std::isfinite(d[0]));
      REQUIRE(std::isfinite(d[1]));
      if (!f.mask.at<std::uint8_t>(v, u)) {
        REQUIRE(d[0] == 0.0f);
        REQUIRE(d[1] == 0.0f);
        continue;
      }
      const int u2 = static_cast<int>(std::lround(u + d[0])), v2 = static_cast<int>(std::lround(v + d[1]));
      REQUIRE(u2 >= 0);
      REQUIRE(u2 < f.mask.cols);
      REQUIRE(v2 >= 0);
      REQUIRE(v2 < f.mask.rows);
      if (!bwd.mask.at<std::uint8_t>(v2, u2)) continue;
      const cv::Vec2f e = bwd.flow.at<cv::Vec2f>(v2, u2);
      err += std::hypot(d[0] + e[0], d[1] + e[1]);
      ++n;
    }
  REQUIRE(n > 1000);
  CHECK(err / n < 0.6);  // nearest-pixel lookup: ≤ ~0.5 px of rounding on a smooth field
}

TEST_CASE("GT mask: occluded, out-of-view and moving-body pixels are invalid", "[sim][flow]") {
  const sim::CameraIntrinsics K{64, 48, 32.0, 32.0, 32.0, 24.0};
  {
    // Sideways translation behind a box: wall pixels next to the box become hidden in frame j.
    const sim::Scene scene = test_scene(true);
    sim::Renderer r(scene, K);
    sim::RenderOutput oi, oj;
    const SE3d Ti = looking_along_y(Vec3d(0, 0, 1.5)), Tj = looking_along_y(Vec3d(0.6, 0, 1.5));
    r.render(Ti, 0, 0, oi);
    r.render(Tj, 0, 0, oj);
    const sim::FlowGt gt = sim::compute_flow(K, oi.depth, oi.object, Ti, Tj, oj.depth, oj.object);
    // The wall moves by −0.6/10·32 ≈ −1.9 px, the nearer box by −0.6/4.5·32 ≈ −4.3 px, so the box
    // slides over the wall pixels just left of its left edge (u ≈ 28.4): u = 26…28 land behind it in j.
    int occluded = 0;
    for (int u = 26; u <= 28; ++u) occluded += gt.mask.at<std::uint8_t>(24, u) == 0;
    CHECK(occluded >= 2);
    CHECK(gt.mask.at<std::uint8_t>(24, 20) == 1);  // far enough left: still visible
    CHECK(gt.mask.at<std::uint8_t>(24, 32) == 1);  // the box itself stays visible
    CHECK(gt.flow.at<cv::Vec2f>(24, 32)[0] == Approx(-0.6 / 4.5 * 32.0).epsilon(1e-4));
    CHECK(gt.flow.at<cv::Vec2f>(2, 5)[0] == Approx(-0.6 / 10.0 * 32.0).epsilon(1e-4));
  }
  {
    // Rotation to the left: the left columns leave the view of frame j.
    const sim::Scene scene = test_scene(false);
    sim::Renderer r(scene, K);
    sim::RenderOutput oi, oj;
    const SE3d Ti = looking_along_y(Vec3d(0, 0, 1.5));
    const SE3d Tj = Ti * SE3d(flowslam::SO3d::exp(Vec3d(0, -0.3, 0)), Vec3d::Zero());
    r.render(Ti, 0, 0, oi);
    r.render(Tj, 0, 0, oj);
    const sim::FlowGt gt = sim::compute_flow(K, oi.depth, oi.object, Ti, Tj, oj.depth, oj.object);
    CHECK(gt.mask.at<std::uint8_t>(10, 1) == 1);
    CHECK(gt.mask.at<std::uint8_t>(10, 62) == 0);
    CHECK(gt.flow.at<cv::Vec2f>(10, 62)[0] == 0.0f);
  }
  {
    // Moving bodies: every pixel on a body is invalid (and the sequence-level GT agrees).
    auto spec = simtest::small(sim::sequence_spec("easy_04"), 160, 120);
    spec.scene.dynamic_objects = 6;
    sim::SequenceGenerator gen(spec);
    int on_body = 0;
    for (int i = 0; i < 200 && on_body == 0; i += 10) {
      const sim::SimFrame a = gen.render(i), b = gen.render(i + 1);
      const sim::FlowGt gt = gen.flow(a, b);
      for (int v = 0; v < a.object.rows; ++v)
        for (int u = 0; u < a.object.cols; ++u)
          if (a.object.at<std::uint8_t>(v, u) != 0 && a.object.at<std::uint8_t>(v, u) != sim::kNoObject) {
            ++on_body;
            REQUIRE(gt.mask.at<std::uint8_t>(v, u) == 0);
          }
    }
    CHECK(on_body > 0);
  }
}

// SPDX-License-Identifier: BSD-3-Clause
// Tests: ORB-SLAM3's 64×48 frame grid (cell assignment and area queries against brute force).
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/features/feature_grid.hpp"

using flowslam::FeatureGrid;
using flowslam::ImageBounds;
using flowslam::Keypoint;

namespace {

std::vector<Keypoint> random_keypoints(int n, const ImageBounds& b, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> ux(b.min_x - 5.0f, b.max_x + 5.0f), uy(b.min_y - 5.0f, b.max_y + 5.0f);
  std::vector<Keypoint> kps(static_cast<std::size_t>(n));
  for (auto& kp : kps) {
    kp.pt = flowslam::Vec2f(ux(rng), uy(rng));
    kp.octave = static_cast<int>(rng() % 8);
  }
  return kps;
}

}  // namespace

TEST_CASE("FeatureGrid assigns cells as ORB-SLAM3's PosInGrid", "[features][grid]") {
  const ImageBounds b = ImageBounds::from_size(640, 480);
  Keypoint a, c, outside;
  a.pt = {0.0f, 0.0f};
  c.pt = {634.0f, 474.0f};  // round(63.4), round(47.4): the last cell
  outside.pt = {635.0f, 10.0f};  // round(635·64/640) = round(63.5) = 64: outside (ORB-SLAM3's rounding quirk)
  const std::vector<Keypoint> kps = {a, c, outside};
  const FeatureGrid g(b, kps);
  CHECK(g.cell_of(a.pt) == std::pair<int, int>(0, 0));
  CHECK(g.cell_of(c.pt) == std::pair<int, int>(63, 47));
  CHECK_FALSE(g.cell_of(outside.pt).has_value());
  CHECK(g.cell_of({-6.0f, 3.0f}) == std::nullopt);   // round(−0.6) = −1
  CHECK(g.cell_of({-4.0f, 3.0f}) == std::pair<int, int>(0, 0));  // round(−0.4) = 0
  CHECK(g.size() == 3);
  CHECK(g.n_in_grid() == 2);
  CHECK(g.cell(0, 0).size() == 1);
  CHECK_THROWS_AS(FeatureGrid(ImageBounds{}, kps), flowslam::Error);
}

TEST_CASE("FeatureGrid::features_in_area equals a brute-force square-window search", "[features][grid]") {
  const ImageBounds b{-12.5f, 650.0f, -7.0f, 490.0f};  // undistorted bounds need not start at 0
  const auto kps = random_keypoints(3000, b, 5);
  const FeatureGrid g(b, kps);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> ux(b.min_x - 30.0f, b.max_x + 30.0f), uy(b.min_y - 30.0f, b.max_y + 30.0f);
  int n_queries = 0, n_mismatch = 0, n_found = 0;
  for (int q = 0; q < 300; ++q) {
    const float x = ux(rng), y = uy(rng);
    const float r = std::uniform_real_distribution<float>(1.0f, 60.0f)(rng);
    const int min_level = static_cast<int>(rng() % 4) - 1;           // −1 .. 2
    const int max_level = rng() % 3 == 0 ? -1 : static_cast<int>(rng() % 8);
    auto got = g.features_in_area(x, y, r, min_level, max_level);
    std::sort(got.begin(), got.end());
    std::vector<std::size_t> want;
    const bool check = min_level > 0 || max_level >= 0;
    for (std::size_t i = 0; i < kps.size(); ++i) {
      if (!g.cell_of(kps[i].pt)) continue;  // only keypoints inside the grid can be found
      if (check && (kps[i].octave < min_level || (max_level >= 0 && kps[i].octave > max_level))) continue;
      if (std::fabs(kps[i].pt.x() - x) < r && std::fabs(kps[i].pt.y() - y) < r) want.push_back(i);
    }
    ++n_queries;
    n_found += static_cast<int>(want.size());
    n_mismatch += got == want ? 0 : 1;
  }
  CHECK(n_queries == 300);
  CHECK(n_found > 1000);  // the queries do find things
  CHECK(n_mismatch == 0);
  CHECK(FeatureGrid().features_in_area(1.0f, 1.0f, 5.0f).empty());
}

// SPDX-License-Identifier: BSD-3-Clause
// Tests: ORB-SLAM3's quadtree keypoint distribution.
#include <algorithm>
#include <numeric>
#include <random>
#include <set>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>

#include "flowslam/features/quadtree.hpp"

using flowslam::distribute_quadtree;

namespace {

std::vector<cv::KeyPoint> random_candidates(int n, int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<cv::KeyPoint> out;
  std::set<std::pair<int, int>> used;
  while (static_cast<int>(out.size()) < n) {
    const int x = static_cast<int>(rng() % static_cast<unsigned>(w));
    const int y = static_cast<int>(rng() % static_cast<unsigned>(h));
    if (!used.insert({x, y}).second) continue;  // FAST with NMS never returns the same pixel twice
    out.emplace_back(cv::Point2f(static_cast<float>(x), static_cast<float>(y)), 7.0f, -1.0f,
                     static_cast<float>(rng() % 200));
  }
  return out;
}

int occupied_cells(const std::vector<cv::KeyPoint>& c, const std::vector<std::size_t>& idx, int w, int h, int gx,
                   int gy) {
  std::set<int> cells;
  for (const auto i : idx) {
    const int cx = std::min(gx - 1, static_cast<int>(c[i].pt.x * static_cast<float>(gx) / static_cast<float>(w)));
    const int cy = std::min(gy - 1, static_cast<int>(c[i].pt.y * static_cast<float>(gy) / static_cast<float>(h)));
    cells.insert(cy * gx + cx);
  }
  return static_cast<int>(cells.size());
}

}  // namespace

TEST_CASE("quadtree keeps about the budget, each index once, and is deterministic", "[features][quadtree]") {
  const int w = 608, h = 448;
  const auto cand = random_candidates(5000, w, h, 7);
  for (const int target : {1, 10, 60, 217, 1000}) {
    const auto kept = distribute_quadtree(cand, w, h, target);
    INFO("target " << target);
    // ORB-SLAM3's rule overshoots by the children of the last split only (< 4 when the target is not tiny).
    CHECK(static_cast<int>(kept.size()) >= target);
    CHECK(static_cast<int>(kept.size()) <= std::max(target + 3, 4));
    const std::set<std::size_t> unique(kept.begin(), kept.end());
    CHECK(unique.size() == kept.size());
    CHECK(*unique.rbegin() < cand.size());
    CHECK(distribute_quadtree(cand, w, h, target) == kept);
  }
}

TEST_CASE("quadtree: fewer candidates than the budget keeps them all", "[features][quadtree]") {
  const auto cand = random_candidates(150, 300, 200, 3);
  // ORB-SLAM3 also stops when a full pass leaves the node count unchanged (every splittable node kept all its
  // candidates in one child), so a few close pairs can still share a node: nearly all, not all, survive.
  const auto kept = distribute_quadtree(cand, 300, 200, 400);
  INFO(kept.size() << " of " << cand.size() << " kept");
  CHECK(kept.size() >= cand.size() * 95 / 100);
  CHECK(kept.size() <= cand.size());
  // Well-separated candidates (a 10-px lattice) are all kept.
  std::vector<cv::KeyPoint> lattice;
  for (int y = 5; y < 200; y += 10) {
    for (int x = 5; x < 300; x += 10) lattice.emplace_back(cv::Point2f(static_cast<float>(x), static_cast<float>(y)), 7.0f);
  }
  auto all_kept = distribute_quadtree(lattice, 300, 200, 1000);
  std::sort(all_kept.begin(), all_kept.end());
  std::vector<std::size_t> all(lattice.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  CHECK(all_kept == all);
  CHECK(distribute_quadtree({}, 300, 200, 10).empty());
  CHECK(distribute_quadtree(cand, 300, 200, 0).empty());
}

TEST_CASE("quadtree keeps the strongest corner of each isolated cluster", "[features][quadtree]") {
  // Four clusters of three corners, one per quadrant; budget 4: one per cluster, the strongest.
  std::vector<cv::KeyPoint> cand;
  const cv::Point2f centres[4] = {{50, 40}, {250, 40}, {50, 160}, {250, 160}};
  for (int c = 0; c < 4; ++c) {
    for (int k = 0; k < 3; ++k) {
      const float response = static_cast<float>(10 * c + (k == c % 3 ? 50 : k));
      cand.emplace_back(centres[c] + cv::Point2f(static_cast<float>(k), static_cast<float>(k)), 7.0f, -1.0f, response);
    }
  }
  auto kept = distribute_quadtree(cand, 300, 200, 4);
  std::sort(kept.begin(), kept.end());
  REQUIRE(kept.size() == 4);
  for (int c = 0; c < 4; ++c) CHECK(kept[static_cast<std::size_t>(c)] == static_cast<std::size_t>(3 * c + c % 3));
}

TEST_CASE("quadtree spreads corners where strongest-N clusters", "[features][quadtree]") {
  // 3000 strong corners packed in the left fifth, 600 weak ones spread everywhere.
  const int w = 600, h = 450;
  std::mt19937 rng(11);
  std::vector<cv::KeyPoint> cand;
  for (int i = 0; i < 3000; ++i) {
    cand.emplace_back(cv::Point2f(static_cast<float>(rng() % 120), static_cast<float>(rng() % 450)), 7.0f, -1.0f,
                      100.0f + static_cast<float>(rng() % 100));
  }
  for (int i = 0; i < 600; ++i) {
    cand.emplace_back(cv::Point2f(static_cast<float>(rng() % 600), static_cast<float>(rng() % 450)), 7.0f, -1.0f,
                      static_cast<float>(rng() % 50));
  }
  const auto kept = distribute_quadtree(cand, w, h, 300);
  std::vector<std::size_t> strongest(cand.size());
  std::iota(strongest.begin(), strongest.end(), std::size_t{0});
  std::stable_sort(strongest.begin(), strongest.end(),
                   [&](std::size_t a, std::size_t b) { return cand[a].response > cand[b].response; });
  strongest.resize(kept.size());
  const int occ_quad = occupied_cells(cand, kept, w, h, 10, 8);
  const int occ_best = occupied_cells(cand, strongest, w, h, 10, 8);
  INFO("occupied 10x8 cells: quadtree " << occ_quad << ", strongest-N " << occ_best);
  CHECK(occ_best <= 16);      // the left fifth: 2 columns × 8 rows
  CHECK(occ_quad >= 70);      // nearly all 80 cells
}

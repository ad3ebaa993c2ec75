// SPDX-License-Identifier: BSD-3-Clause
// Tests: ORB-SLAM3's quadtree keypoint distribution.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <set>
#include <span>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>

#include "flowslam/features/quadtree.hpp"

using flowslam::distribute_quadtree;

/// The previous implementation (one std::vector of keys per node), kept as the reference of the flat-pool
/// `distribute_quadtree`: same nodes, same split order, same tie rules.
namespace reference {

struct QuadNode {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  std::vector<std::uint32_t> keys;
  bool no_more = false;  ///< holds exactly one candidate: never split again (ORB-SLAM3 `bNoMore`)
  bool alive = true;     ///< false once split into its children
};

/// Splits `n` into its four quadrants (ORB-SLAM3 `ExtractorNode::DivideNode`): the split point is
/// x0 + ceil(w/2), y0 + ceil(h/2); a candidate goes left when x < split x and up when y < split y. Children in
/// the order upper left, upper right, lower left, lower right; each keeps the input order of its candidates.
std::array<QuadNode, 4> split_node(const QuadNode& n, std::span<const cv::KeyPoint> cand) {
  const int half_x = static_cast<int>(std::ceil(static_cast<float>(n.x1 - n.x0) / 2.0f));
  const int half_y = static_cast<int>(std::ceil(static_cast<float>(n.y1 - n.y0) / 2.0f));
  const int mx = n.x0 + half_x, my = n.y0 + half_y;
  std::array<QuadNode, 4> c;
  c[0].x0 = n.x0, c[0].y0 = n.y0, c[0].x1 = mx, c[0].y1 = my;  // upper left
  c[1].x0 = mx, c[1].y0 = n.y0, c[1].x1 = n.x1, c[1].y1 = my;  // upper right
  c[2].x0 = n.x0, c[2].y0 = my, c[2].x1 = mx, c[2].y1 = n.y1;  // lower left
  c[3].x0 = mx, c[3].y0 = my, c[3].x1 = n.x1, c[3].y1 = n.y1;  // lower right
  for (auto& ch : c) ch.keys.reserve(n.keys.size());
  for (const std::uint32_t k : n.keys) {
    const cv::Point2f& p = cand[k].pt;
    const bool left = p.x < static_cast<float>(mx);
    const bool up = p.y < static_cast<float>(my);
    c[static_cast<std::size_t>((left ? 0 : 1) + (up ? 0 : 2))].keys.push_back(k);
  }
  for (auto& ch : c) ch.no_more = ch.keys.size() == 1;
  return c;
}


std::vector<std::size_t> reference_quadtree(std::span<const cv::KeyPoint> candidates,
                                                                  int width, int height, int n_target) {
  std::vector<std::size_t> kept;
  if (candidates.empty() || n_target <= 0 || width <= 0 || height <= 0) return kept;
  const std::size_t target = static_cast<std::size_t>(n_target);

    std::vector<QuadNode> nodes;  // every node ever made; `alive` marks the current leaves
  nodes.reserve(4 * target + 16);

  // Root nodes: round(width/height) side by side, each hX wide (float), corners truncated to integers.
  const int n_roots = std::max(1, static_cast<int>(std::lround(static_cast<double>(width) / height)));
  const float h_x = static_cast<float>(width) / static_cast<float>(n_roots);
  for (int i = 0; i < n_roots; ++i) {
    QuadNode n;
    n.x0 = static_cast<int>(h_x * static_cast<float>(i));
    n.x1 = static_cast<int>(h_x * static_cast<float>(i + 1));
    n.y0 = 0;
    n.y1 = height;
    nodes.push_back(std::move(n));
  }
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const int r = std::clamp(static_cast<int>(candidates[k].pt.x / h_x), 0, n_roots - 1);
    nodes[static_cast<std::size_t>(r)].keys.push_back(static_cast<std::uint32_t>(k));
  }
  std::size_t n_alive = 0;
  for (auto& n : nodes) {
    n.no_more = n.keys.size() == 1;
    n.alive = !n.keys.empty();
    n_alive += n.alive ? 1 : 0;
  }

  // Splits node `i`, appends its non-empty children; `splittable` (optional) gets the indices of the children
  // with more than one candidate.
  auto split = [&](std::size_t i, std::vector<std::size_t>* splittable) {
    auto children = split_node(nodes[i], candidates);
    nodes[i].alive = false;
    nodes[i].keys = {};
    --n_alive;
    for (auto& ch : children) {
      if (ch.keys.empty()) continue;
      const bool more = ch.keys.size() > 1;
      nodes.push_back(std::move(ch));
      ++n_alive;
      if (more && splittable != nullptr) splittable->push_back(nodes.size() - 1);
    }
  };

  std::vector<std::size_t> splittable, next_splittable, order;
  bool finish = false;
  while (!finish) {
    // One full pass: split every leaf that holds more than one candidate.
    const std::size_t prev_alive = n_alive;
    splittable.clear();
    const std::size_t n_nodes = nodes.size();
    for (std::size_t i = 0; i < n_nodes; ++i) {
      if (nodes[i].alive && !nodes[i].no_more) split(i, &splittable);
    }
    if (n_alive >= target || n_alive == prev_alive) {
      finish = true;
    } else if (n_alive + 3 * splittable.size() > target) {
      // The next full pass could overshoot: split the most populated leaves first, one at a time.
      while (!finish) {
        const std::size_t prev = n_alive;
        order = splittable;
        // Most candidates first; ties: the node created first (ORB-SLAM3 compares addresses here).
        std::stable_sort(order.begin(), order.end(),
                         [&](std::size_t a, std::size_t b) { return nodes[a].keys.size() > nodes[b].keys.size(); });
        next_splittable.clear();
        for (const std::size_t i : order) {
          split(i, &next_splittable);
          if (n_alive >= target) break;
        }
        splittable.swap(next_splittable);
        if (n_alive >= target || n_alive == prev) finish = true;
      }
    }
  }

  // Each leaf keeps its strongest candidate (first maximum in input order, as ORB-SLAM3's strict '>').
  kept.reserve(n_alive);
  for (const auto& n : nodes) {
    if (!n.alive) continue;
    std::uint32_t best = n.keys.front();
    for (const std::uint32_t k : n.keys) {
      if (candidates[k].response > candidates[best].response) best = k;
    }
    kept.push_back(best);
  }
  return kept;
}

}  // namespace reference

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

TEST_CASE("quadtree equals the reference implementation, with reused buffers", "[features][quadtree]") {
  flowslam::QuadtreeScratch scratch;  // reused across every call below
  std::vector<std::size_t> kept;
  int cases = 0, different = 0;
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{608, 448}, {140, 100}, {100, 300}, {1209, 344}, {30, 30}}) {
    for (const int n : {1, 2, 7, 150, 3000, 20000}) {
      // Clustered and uniform candidates; ties in the responses (rng % 8) exercise the first-maximum rule.
      std::mt19937 rng(static_cast<unsigned>(w * 31 + n));
      std::vector<cv::KeyPoint> cand = random_candidates(std::min(n, w * h / 2), w, h, static_cast<unsigned>(n + h));
      for (std::size_t i = 0; i < cand.size(); i += 3) cand[i].response = static_cast<float>(rng() % 8);
      for (std::size_t i = 1; i < cand.size(); i += 5) cand[i].pt = cand[i - 1].pt + cv::Point2f(1.0f, 0.0f);
      for (const int target : {1, 5, 60, 217, 1000, 5000}) {
        flowslam::distribute_quadtree(cand, w, h, target, scratch, kept);
        ++cases;
        different += kept == reference::reference_quadtree(cand, w, h, target) ? 0 : 1;
        different += kept == distribute_quadtree(cand, w, h, target) ? 0 : 1;
      }
    }
  }
  CHECK(cases == 180);
  CHECK(different == 0);
}

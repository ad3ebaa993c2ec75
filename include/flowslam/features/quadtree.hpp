// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: ORB-SLAM3's quadtree ("octree") keypoint distribution (`ORBextractor::DistributeOctTree`).
//
// The detection area of one pyramid level is split recursively into quadrants until there are as many
// non-empty nodes as the level's feature budget; each node then keeps its strongest corner. The result is a
// budget-sized, spatially even set (ORB-SLAM3 spec §2.2; Mur-Artal et al. 2015, ORB-SLAM, §III-A).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// A quadtree node: an integer rectangle [x0, x1) × [y0, y1) (ORB-SLAM3's `ExtractorNode` corners UL/BR are
/// integer points) and the indices of the candidates inside it, in input order: `count` entries of the scratch's
/// key pool from `first`.
struct QuadNode {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  std::uint32_t first = 0, count = 0;
  bool no_more = false;  ///< holds exactly one candidate: never split again (ORB-SLAM3 `bNoMore`)
  bool alive = true;     ///< false once split into its children
};

}  // namespace detail

/// Buffers of `distribute_quadtree`, reusable between calls (one per concurrent call).
struct QuadtreeScratch {
  std::vector<detail::QuadNode> nodes;  ///< every node ever made; `alive` marks the current leaves
  std::vector<std::uint32_t> keys;      ///< candidate indices; each node's are a contiguous run
  std::vector<std::uint8_t> quadrant;   ///< per key of the node being split: its child (0–3)
  std::vector<std::size_t> splittable, next_splittable, order;
};

/// ORB-SLAM3's quadtree distribution of FAST candidates over a `width`×`height` area.
///
/// @param candidates corners in area coordinates (origin at the area's top-left corner), with their response.
/// @param width, height the area (ORB-SLAM3: the level's detection area, [16, cols−16] × [16, rows−16]).
/// @param n_target the level's feature budget.
/// @param[out] kept indices into `candidates` of the kept corners, one per final node (the node's highest
///         response; the first one in input order on ties), in a deterministic order that carries no meaning.
///
/// Rules (ORB-SLAM3 `DistributeOctTree`, spec §2.2): start with round(width/height) root nodes side by side
/// along x; split every node holding more than one candidate into 4 and drop empty children; stop when the
/// node count reaches `n_target` or stops changing. Once the next full split could overshoot
/// (`nodes + 3·splittable > n_target`), split the most populated nodes first, one at a time, and stop as soon
/// as the budget is reached. As in ORB-SLAM3 the result can exceed `n_target` by at most 3 (the children of the
/// last split), except when the very first split already does (a budget below about 4 × the root count), and it
/// comes in below the budget when there are too few candidates.
///
/// A split (ORB-SLAM3 `ExtractorNode::DivideNode`) cuts at x0 + ceil(w/2), y0 + ceil(h/2); a candidate goes left
/// when x < split x and up when y < split y; the children come in the order upper left, upper right, lower left,
/// lower right, each keeping the input order of its candidates.
///
/// Deviations, both for determinism and robustness: ORB-SLAM3 breaks ties between equally populated nodes by
/// comparing node *addresses* (`std::sort` of (size, pointer) pairs), which depends on the allocator; here ties
/// go to the node created first. ORB-SLAM3 divides by zero when width/height < 0.5; here there is at least one
/// root.
inline void distribute_quadtree(std::span<const cv::KeyPoint> candidates, int width, int height, int n_target,
                                QuadtreeScratch& s, std::vector<std::size_t>& kept) {
  kept.clear();
  if (candidates.empty() || n_target <= 0 || width <= 0 || height <= 0) return;
  const std::size_t target = static_cast<std::size_t>(n_target);
  using detail::QuadNode;
  auto& nodes = s.nodes;
  auto& keys = s.keys;
  nodes.clear();
  keys.clear();
  nodes.reserve(4 * target + 16);
  keys.reserve(candidates.size() * 8);

  // Root nodes: round(width/height) side by side, each hX wide (float), corners truncated to integers.
  const int n_roots = std::max(1, static_cast<int>(std::lround(static_cast<double>(width) / height)));
  const float h_x = static_cast<float>(width) / static_cast<float>(n_roots);
  for (int i = 0; i < n_roots; ++i) {
    QuadNode n;
    n.x0 = static_cast<int>(h_x * static_cast<float>(i));
    n.x1 = static_cast<int>(h_x * static_cast<float>(i + 1));
    n.y0 = 0;
    n.y1 = height;
    nodes.push_back(n);
  }
  {
    // Candidates to roots, each root's in input order.
    std::vector<std::uint32_t>& root_of = s.keys;  // temporarily: root index per candidate
    root_of.resize(candidates.size());
    std::vector<std::uint32_t> counts(static_cast<std::size_t>(n_roots), 0);
    for (std::size_t k = 0; k < candidates.size(); ++k) {
      const auto r = static_cast<std::uint32_t>(std::clamp(static_cast<int>(candidates[k].pt.x / h_x), 0, n_roots - 1));
      root_of[k] = r;
      ++counts[r];
    }
    std::vector<std::uint32_t> next(static_cast<std::size_t>(n_roots), 0);
    std::uint32_t first = static_cast<std::uint32_t>(candidates.size());  // the keys follow the root indices
    for (int r = 0; r < n_roots; ++r) {
      nodes[static_cast<std::size_t>(r)].first = first;
      nodes[static_cast<std::size_t>(r)].count = counts[static_cast<std::size_t>(r)];
      next[static_cast<std::size_t>(r)] = first;
      first += counts[static_cast<std::size_t>(r)];
    }
    keys.resize(first);
    for (std::size_t k = 0; k < candidates.size(); ++k) keys[next[root_of[k]]++] = static_cast<std::uint32_t>(k);
  }
  std::size_t n_alive = 0;
  for (auto& n : nodes) {
    n.no_more = n.count == 1;
    n.alive = n.count > 0;
    n_alive += n.alive ? 1 : 0;
  }

  // Splits node `i`: its non-empty children are appended (their keys after the pool's end), `splittable`
  // (optional) gets the indices of those with more than one candidate.
  auto split = [&](std::size_t i, std::vector<std::size_t>* splittable) {
    const QuadNode n = nodes[i];
    const int half_x = static_cast<int>(std::ceil(static_cast<float>(n.x1 - n.x0) / 2.0f));
    const int half_y = static_cast<int>(std::ceil(static_cast<float>(n.y1 - n.y0) / 2.0f));
    const int mx = n.x0 + half_x, my = n.y0 + half_y;
    const auto fx = static_cast<float>(mx), fy = static_cast<float>(my);
    std::uint32_t count[4] = {0, 0, 0, 0};
    s.quadrant.resize(n.count);
    for (std::uint32_t k = 0; k < n.count; ++k) {
      const cv::Point2f& p = candidates[keys[n.first + k]].pt;
      const auto q = static_cast<std::uint8_t>((p.x < fx ? 0 : 1) + (p.y < fy ? 0 : 2));
      s.quadrant[k] = q;
      ++count[q];
    }
    std::uint32_t start[4];
    auto base = static_cast<std::uint32_t>(keys.size());
    for (int q = 0; q < 4; ++q) {
      start[q] = base;
      base += count[q];
    }
    keys.resize(base);
    std::uint32_t put[4] = {start[0], start[1], start[2], start[3]};
    for (std::uint32_t k = 0; k < n.count; ++k) keys[put[s.quadrant[k]]++] = keys[n.first + k];
    nodes[i].alive = false;
    --n_alive;
    const int cx0[4] = {n.x0, mx, n.x0, mx}, cy0[4] = {n.y0, n.y0, my, my};
    const int cx1[4] = {mx, n.x1, mx, n.x1}, cy1[4] = {my, my, n.y1, n.y1};
    for (int q = 0; q < 4; ++q) {
      if (count[q] == 0) continue;
      QuadNode c;
      c.x0 = cx0[q], c.y0 = cy0[q], c.x1 = cx1[q], c.y1 = cy1[q];
      c.first = start[q];
      c.count = count[q];
      c.no_more = count[q] == 1;
      nodes.push_back(c);
      ++n_alive;
      if (count[q] > 1 && splittable != nullptr) splittable->push_back(nodes.size() - 1);
    }
  };

  auto& splittable = s.splittable;
  auto& next_splittable = s.next_splittable;
  auto& order = s.order;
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
                         [&](std::size_t a, std::size_t b) { return nodes[a].count > nodes[b].count; });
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
    std::uint32_t best = keys[n.first];
    for (std::uint32_t k = 1; k < n.count; ++k) {
      const std::uint32_t c = keys[n.first + k];
      if (candidates[c].response > candidates[best].response) best = c;
    }
    kept.push_back(best);
  }
}

/// `distribute_quadtree` with its own buffers, returning the kept indices.
[[nodiscard]] inline std::vector<std::size_t> distribute_quadtree(std::span<const cv::KeyPoint> candidates, int width,
                                                                  int height, int n_target) {
  QuadtreeScratch s;
  std::vector<std::size_t> kept;
  distribute_quadtree(candidates, width, height, n_target, s, kept);
  return kept;
}

FLOWSLAM_END_NAMESPACE

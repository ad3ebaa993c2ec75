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
/// integer points) and the indices of the candidates inside it, in input order.
struct QuadNode {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  std::vector<std::uint32_t> keys;
  bool no_more = false;  ///< holds exactly one candidate: never split again (ORB-SLAM3 `bNoMore`)
  bool alive = true;     ///< false once split into its children
};

/// Splits `n` into its four quadrants (ORB-SLAM3 `ExtractorNode::DivideNode`): the split point is
/// x0 + ceil(w/2), y0 + ceil(h/2); a candidate goes left when x < split x and up when y < split y. Children in
/// the order upper left, upper right, lower left, lower right; each keeps the input order of its candidates.
inline std::array<QuadNode, 4> split_node(const QuadNode& n, std::span<const cv::KeyPoint> cand) {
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

}  // namespace detail

/// ORB-SLAM3's quadtree distribution of FAST candidates over a `width`×`height` area.
///
/// @param candidates corners in area coordinates (origin at the area's top-left corner), with their response.
/// @param width, height the area (ORB-SLAM3: the level's detection area, [16, cols−16] × [16, rows−16]).
/// @param n_target the level's feature budget.
/// @return indices into `candidates` of the kept corners, one per final node (the node's highest response;
///         the first one in input order on ties), in a deterministic order that carries no meaning.
///
/// Rules (ORB-SLAM3 `DistributeOctTree`, spec §2.2): start with round(width/height) root nodes side by side
/// along x; split every node holding more than one candidate into 4 and drop empty children; stop when the
/// node count reaches `n_target` or stops changing. Once the next full split could overshoot
/// (`nodes + 3·splittable > n_target`), split the most populated nodes first, one at a time, and stop as soon
/// as the budget is reached. As in ORB-SLAM3 the result can exceed `n_target` by at most 3 (the children of the
/// last split), except when the very first split already does (a budget below about 4 × the root count), and it
/// comes in below the budget when there are too few candidates.
///
/// Deviations, both for determinism and robustness: ORB-SLAM3 breaks ties between equally populated nodes by
/// comparing node *addresses* (`std::sort` of (size, pointer) pairs), which depends on the allocator; here ties
/// go to the node created first. ORB-SLAM3 divides by zero when width/height < 0.5; here there is at least one
/// root.
[[nodiscard]] inline std::vector<std::size_t> distribute_quadtree(std::span<const cv::KeyPoint> candidates,
                                                                  int width, int height, int n_target) {
  std::vector<std::size_t> kept;
  if (candidates.empty() || n_target <= 0 || width <= 0 || height <= 0) return kept;
  const std::size_t target = static_cast<std::size_t>(n_target);

  using detail::QuadNode;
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
    auto children = detail::split_node(nodes[i], candidates);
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

FLOWSLAM_END_NAMESPACE

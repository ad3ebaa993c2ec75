// SPDX-License-Identifier: BSD-3-Clause
// flowslam/frontend: ORB-SLAM3's map-free matching primitives (`ORBmatcher.cc`, spec §3): rotation histogram, best
// two Hamming matches, SearchForInitialization, SearchByBoW, SearchForTriangulation, F12, epipolar test, scale.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/features/descriptor.hpp"
#include "flowslam/features/feature_grid.hpp"
#include "flowslam/features/keypoint.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/geometry/so3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3 rotation-consistency check (HISTO_LENGTH 30 with the round(Δ/30) bin quirk: spec §3). Δ = angle_from −
/// angle_to mod 360.
///
/// ORB-SLAM3 files Δ ∈ [0, 360) under bin round(Δ · (1/30)) (`factor = 1.0f/HISTO_LENGTH`, float), so only bins 0 … 12
/// are used, 30° wide, bin 0 holding [0°, 15°) and bin 12 [345°, 360°) — two bins for the same ±15° around zero.
/// The check keeps the matches of the 3 most populated bins (`ComputeThreeMaxima`: strict >, so the lower bin wins a
/// tie); the 2nd and 3rd are dropped too when they hold < 0.1 × the 1st's count (the 3rd alone when only it is below).
/// Reproduced as is.
class RotationHistogram {
 public:
  /// ORB-SLAM3 `HISTO_LENGTH`.
  static constexpr int kLength = 30;

  /// The bin ORB-SLAM3 files Δ = angle_from − angle_to under (degrees, both in [0, 360); other values are wrapped).
  [[nodiscard]] static int bin_of(float angle_from_deg, float angle_to_deg) {
    float rot = angle_from_deg - angle_to_deg;
    if (rot < 0.0f) rot += 360.0f;
    if (!(rot >= 0.0f && rot < 360.0f)) {  // outside ORB-SLAM3's domain (it asserts): wrap
      rot = std::fmod(rot, 360.0f);
      if (rot < 0.0f) rot += 360.0f;
      if (!(rot >= 0.0f && rot < 360.0f)) rot = 0.0f;  // NaN / inf
    }
    constexpr float kFactor = 1.0f / static_cast<float>(kLength);
    int bin = static_cast<int>(std::round(rot * kFactor));
    if (bin == kLength) bin = 0;
    return bin;
  }

  void add(float angle_from_deg, float angle_to_deg, int match_id) {
    bins_[static_cast<std::size_t>(bin_of(angle_from_deg, angle_to_deg))].push_back(match_id);
  }

  /// The kept bins, most populated first; −1 where none (ORB-SLAM3 `ComputeThreeMaxima`).
  [[nodiscard]] std::array<int, 3> top_bins() const {
    std::size_t max1 = 0, max2 = 0, max3 = 0;
    int ind1 = -1, ind2 = -1, ind3 = -1;
    for (int i = 0; i < kLength; ++i) {
      const std::size_t s = bins_[static_cast<std::size_t>(i)].size();
      if (s > max1) {
        max3 = max2;
        max2 = max1;
        max1 = s;
        ind3 = ind2;
        ind2 = ind1;
        ind1 = i;
      } else if (s > max2) {
        max3 = max2;
        max2 = s;
        ind3 = ind2;
        ind2 = i;
      } else if (s > max3) {
        max3 = s;
        ind3 = i;
      }
    }
    // ORB-SLAM3: float comparisons against 0.1f · max1.
    if (static_cast<float>(max2) < 0.1f * static_cast<float>(max1)) {
      ind2 = -1;
      ind3 = -1;
    } else if (static_cast<float>(max3) < 0.1f * static_cast<float>(max1)) {
      ind3 = -1;
    }
    return {ind1, ind2, ind3};
  }

  /// match ids outside the 3 most populated bins (the 2nd and 3rd also rejected when < 0.1 × the 1st's count).
  /// Bin by bin, in insertion order within a bin.
  [[nodiscard]] std::vector<int> rejected() const {
    const std::array<int, 3> top = top_bins();
    std::vector<int> out;
    for (int i = 0; i < kLength; ++i) {
      if (i == top[0] || i == top[1] || i == top[2]) continue;
      const auto& b = bins_[static_cast<std::size_t>(i)];
      out.insert(out.end(), b.begin(), b.end());
    }
    return out;
  }

  /// The ids filed under bin i (0 ≤ i < 30).
  [[nodiscard]] const std::vector<int>& bin(int i) const { return bins_.at(static_cast<std::size_t>(i)); }
  void clear() {
    for (auto& b : bins_) b.clear();
  }

 private:
  std::array<std::vector<int>, kLength> bins_;
};

/// The best and second-best candidate of a descriptor search (ORB-SLAM3's bestDist / bestDist2 / bestLevel /
/// bestLevel2, initialised to 256 and −1).
struct DescriptorMatch {
  int index = -1;             ///< keypoint index of the best candidate, −1 when none
  int distance = 256;         ///< its Hamming distance
  int second_distance = 256;  ///< the second-best distance (256 when fewer than two candidates)
  int octave = -1;            ///< octave of the best candidate
  int second_octave = -1;     ///< octave of the candidate that gave second_distance
};

/// Best and second-best Hamming distance of `query` over the candidate keypoint indices; skip(i) → ignored.
///
/// ORB-SLAM3's inner loop (`SearchByProjection`): `dist < best` shifts best to second, else `dist < second` replaces
/// second, so the first of equally distant candidates stays best. `skip` is called with the candidate index
/// (std::size_t) and returns true to leave it out (e.g. a keypoint already holding a map point).
template <class Skip>
[[nodiscard]] DescriptorMatch best_two_matches(const Descriptor& query, const Features& features,
                                               std::span<const std::size_t> candidates, Skip&& skip) {
  DescriptorMatch m;
  for (const std::size_t i : candidates) {
    if (skip(i)) continue;
    const int dist = hamming_distance(query, features.descriptors[i]);
    if (dist < m.distance) {
      m.second_distance = m.distance;
      m.second_octave = m.octave;
      m.distance = dist;
      m.index = static_cast<int>(i);
      m.octave = features.keypoints[i].octave;
    } else if (dist < m.second_distance) {
      m.second_distance = dist;
      m.second_octave = features.keypoints[i].octave;
    }
  }
  return m;
}

/// best_two_matches without skipping.
[[nodiscard]] inline DescriptorMatch best_two_matches(const Descriptor& query, const Features& features,
                                                      std::span<const std::size_t> candidates) {
  return best_two_matches(query, features, candidates, [](std::size_t) { return false; });
}

namespace detail {

/// Checks that a usable mask has one entry per keypoint (an empty mask means "all usable").
inline void check_usable_mask(std::span<const char> usable, std::size_t n, const char* what) {
  if (!usable.empty() && usable.size() != n) {
    throw Error(std::string(what) + ": usable mask has " + std::to_string(usable.size()) + " entries for " +
                std::to_string(n) + " keypoints");
  }
}
[[nodiscard]] inline bool is_usable(std::span<const char> usable, std::size_t i) {
  return usable.empty() || usable[i] != 0;
}

/// Visits the vocabulary nodes present in both direct indices, in increasing id order, as DBoW2's FeatureVector
/// walk in ORB-SLAM3 (equal ids: both advance; otherwise the smaller one jumps to lower_bound of the other).
template <class Visit>
inline void for_each_common_node(const FeatureVector& fv1, const FeatureVector& fv2, Visit&& visit) {
  auto it1 = fv1.begin();
  auto it2 = fv2.begin();
  while (it1 != fv1.end() && it2 != fv2.end()) {
    if (it1->first == it2->first) {
      visit(it1->second, it2->second);
      ++it1;
      ++it2;
    } else if (it1->first < it2->first) {
      it1 = fv1.lower_bound(it2->first);
    } else {
      it2 = fv2.lower_bound(it1->first);
    }
  }
}

}  // namespace detail

/// ORB-SLAM3 SearchForInitialization(F1, F2, prevMatched, windowSize=100), ratio 0.9, TH_LOW, orientation check,
/// octave-0 keypoints only, one-to-one (a better later match replaces an earlier one). `grid2` is built on f2's
/// keypoints (positions as used for matching). matches12[i1] = i2 or -1 (resized to f1.size()); prev_matched[i1]
/// updated to the matched f2 position. Returns the number of matches.
///
/// Per octave-0 keypoint i1 (spec §3): the octave-0 f2 keypoints in the square window ±`window` around
/// prev_matched[i1] (`GetFeaturesInArea(x, y, 100, 0, 0)`); candidates already matched at a distance ≤ the current
/// one are skipped (`vMatchedDistance`); accepted when best ≤ TH_LOW (50) and best < ratio · second (float). A
/// claimed i2 is released by its previous i1. With the orientation check, the i1 of every accepted match go into a
/// RotationHistogram (Δ = angle1 − angle2) and those outside its top bins are unmatched; ORB-SLAM3 leaves the entries
/// of replaced matches in the histogram, and so does this. prev_matched[i1] becomes f2.keypoints[i2].pt for every
/// final match (the positions grid2 is expected to hold). When prev_matched does not have f1.size() entries it is
/// first set to f1's keypoint positions (what ORB-SLAM3's tracker does when it picks the first frame).
inline int search_for_initialization(const Features& f1, const Features& f2, const FeatureGrid& grid2,
                                     std::vector<Vec2f>& prev_matched, std::vector<int>& matches12,
                                     float window = 100.0f, float ratio = 0.9f, bool check_orientation = true) {
  if (grid2.size() != f2.size()) {
    throw Error("search_for_initialization: grid2 holds " + std::to_string(grid2.size()) + " keypoints, f2 has " +
                std::to_string(f2.size()));
  }
  if (prev_matched.size() != f1.size()) {
    prev_matched.resize(f1.size());
    for (std::size_t i = 0; i < f1.size(); ++i) prev_matched[i] = f1.keypoints[i].pt;
  }
  matches12.assign(f1.size(), -1);
  std::vector<int> matched_distance(f2.size(), std::numeric_limits<int>::max());
  std::vector<int> matches21(f2.size(), -1);
  RotationHistogram histogram;
  int n_matches = 0;
  for (std::size_t i1 = 0; i1 < f1.size(); ++i1) {
    const Keypoint& kp1 = f1.keypoints[i1];
    if (kp1.octave > 0) continue;
    const Vec2f& p = prev_matched[i1];
    const std::vector<std::size_t> candidates = grid2.features_in_area(p.x(), p.y(), window, kp1.octave, kp1.octave);
    if (candidates.empty()) continue;
    const Descriptor& d1 = f1.descriptors[i1];
    int best = std::numeric_limits<int>::max();
    int second = std::numeric_limits<int>::max();
    int best_i2 = -1;
    for (const std::size_t i2 : candidates) {
      const int dist = hamming_distance(d1, f2.descriptors[i2]);
      if (matched_distance[i2] <= dist) continue;
      if (dist < best) {
        second = best;
        best = dist;
        best_i2 = static_cast<int>(i2);
      } else if (dist < second) {
        second = dist;
      }
    }
    if (best > kHammingThLow) continue;
    if (!(static_cast<float>(best) < static_cast<float>(second) * ratio)) continue;
    const auto j = static_cast<std::size_t>(best_i2);
    if (matches21[j] >= 0) {
      matches12[static_cast<std::size_t>(matches21[j])] = -1;
      --n_matches;
    }
    matches12[i1] = best_i2;
    matches21[j] = static_cast<int>(i1);
    matched_distance[j] = best;
    ++n_matches;
    if (check_orientation) histogram.add(kp1.angle, f2.keypoints[j].angle, static_cast<int>(i1));
  }
  if (check_orientation) {
    for (const int i1 : histogram.rejected()) {
      if (matches12[static_cast<std::size_t>(i1)] >= 0) {
        matches12[static_cast<std::size_t>(i1)] = -1;
        --n_matches;
      }
    }
  }
  for (std::size_t i1 = 0; i1 < f1.size(); ++i1) {
    if (matches12[i1] >= 0) prev_matched[i1] = f2.keypoints[static_cast<std::size_t>(matches12[i1])].pt;
  }
  return n_matches;
}

/// ORB-SLAM3 SearchByBoW(KF, F): features compared only within the same vocabulary node (FeatureVector, nodes visited
/// in increasing id order in both); only i1 with usable1[i1] and i2 with usable2[i2]; accept best ≤ max_distance and
/// best < ratio × second; an i2 already taken is skipped (first wins); orientation check optional. Returns (i1, i2)
/// pairs sorted by i1.
///
/// ORB-SLAM3 calls it with ratio 0.7 (TrackReferenceKeyFrame) and 0.75 (Relocalization), the orientation check on,
/// max_distance TH_LOW (50); f1 is the keyframe (usable1: keypoints with a good map point), f2 the frame. Within a
/// node, i1 in the node's index order; the histogram is filed by i2 (Δ = angle1 − angle2) and the rejected i2 are
/// released. An empty mask means all keypoints are usable.
[[nodiscard]] inline std::vector<std::pair<int, int>> search_by_bow(const FeatureVector& fv1, const Features& f1,
                                                                    std::span<const char> usable1,
                                                                    const FeatureVector& fv2, const Features& f2,
                                                                    std::span<const char> usable2, float ratio,
                                                                    bool check_orientation,
                                                                    int max_distance = kHammingThLow) {
  detail::check_usable_mask(usable1, f1.size(), "search_by_bow");
  detail::check_usable_mask(usable2, f2.size(), "search_by_bow");
  std::vector<int> match1_of2(f2.size(), -1);
  RotationHistogram histogram;
  detail::for_each_common_node(fv1, fv2, [&](const std::vector<std::uint32_t>& idx1,
                                             const std::vector<std::uint32_t>& idx2) {
    for (const std::uint32_t i1 : idx1) {
      if (i1 >= f1.size() || !detail::is_usable(usable1, i1)) continue;
      const Descriptor& d1 = f1.descriptors[i1];
      int best = 256;
      int second = 256;
      int best_i2 = -1;
      for (const std::uint32_t i2 : idx2) {
        if (i2 >= f2.size() || !detail::is_usable(usable2, i2) || match1_of2[i2] >= 0) continue;
        const int dist = hamming_distance(d1, f2.descriptors[i2]);
        if (dist < best) {
          second = best;
          best = dist;
          best_i2 = static_cast<int>(i2);
        } else if (dist < second) {
          second = dist;
        }
      }
      if (best_i2 < 0 || best > max_distance) continue;
      if (!(static_cast<float>(best) < ratio * static_cast<float>(second))) continue;
      match1_of2[static_cast<std::size_t>(best_i2)] = static_cast<int>(i1);
      if (check_orientation) {
        histogram.add(f1.keypoints[i1].angle, f2.keypoints[static_cast<std::size_t>(best_i2)].angle, best_i2);
      }
    }
  });
  if (check_orientation) {
    for (const int i2 : histogram.rejected()) match1_of2[static_cast<std::size_t>(i2)] = -1;
  }
  std::vector<std::pair<int, int>> out;
  for (std::size_t i2 = 0; i2 < match1_of2.size(); ++i2) {
    if (match1_of2[i2] >= 0) out.emplace_back(match1_of2[i2], static_cast<int>(i2));
  }
  std::sort(out.begin(), out.end());
  return out;
}

/// ORB-SLAM3 SearchForTriangulation: same node; usable masks (keypoints without a map point); for each i1 the i2 with
/// the smallest distance ≤ max_distance among those not yet matched and with accept(i1, i2) true (the caller's epipole
/// + epipolar tests); no ratio test; orientation check optional (ORB-SLAM3: off). Returns (i1, i2) pairs.
///
/// As ORB-SLAM3's loop: candidates farther than the best so far are skipped before `accept` is called, and a later
/// candidate at the *same* distance that passes `accept` replaces the earlier one (`dist > bestDist` → skip). accept
/// is called as accept(int i1, int i2). Deviation: ORB-SLAM3 v1.0 declares `vbMatched2` ("if we have already matched
/// … skip") but never sets it, so one i2 can end up matched to several i1; here a matched i2 is taken (first i1 in
/// node order wins), as its comment intends. The histogram (when on) is filed by i1. Pairs sorted by i1.
template <class Accept>
[[nodiscard]] std::vector<std::pair<int, int>> search_for_triangulation(
    const FeatureVector& fv1, const Features& f1, std::span<const char> usable1, const FeatureVector& fv2,
    const Features& f2, std::span<const char> usable2, Accept&& accept, bool check_orientation = false,
    int max_distance = kHammingThLow) {
  detail::check_usable_mask(usable1, f1.size(), "search_for_triangulation");
  detail::check_usable_mask(usable2, f2.size(), "search_for_triangulation");
  std::vector<int> matches12(f1.size(), -1);
  std::vector<char> matched2(f2.size(), 0);
  RotationHistogram histogram;
  detail::for_each_common_node(fv1, fv2, [&](const std::vector<std::uint32_t>& idx1,
                                             const std::vector<std::uint32_t>& idx2) {
    for (const std::uint32_t i1 : idx1) {
      if (i1 >= f1.size() || !detail::is_usable(usable1, i1) || matches12[i1] >= 0) continue;
      const Descriptor& d1 = f1.descriptors[i1];
      int best = max_distance;
      int best_i2 = -1;
      for (const std::uint32_t i2 : idx2) {
        if (i2 >= f2.size() || matched2[i2] != 0 || !detail::is_usable(usable2, i2)) continue;
        const int dist = hamming_distance(d1, f2.descriptors[i2]);
        if (dist > max_distance || dist > best) continue;
        if (accept(static_cast<int>(i1), static_cast<int>(i2))) {
          best_i2 = static_cast<int>(i2);
          best = dist;
        }
      }
      if (best_i2 < 0) continue;
      matches12[i1] = best_i2;
      matched2[static_cast<std::size_t>(best_i2)] = 1;
      if (check_orientation) {
        histogram.add(f1.keypoints[i1].angle, f2.keypoints[static_cast<std::size_t>(best_i2)].angle,
                      static_cast<int>(i1));
      }
    }
  });
  if (check_orientation) {
    for (const int i1 : histogram.rejected()) {
      const auto k = static_cast<std::size_t>(i1);
      if (matches12[k] >= 0) matched2[static_cast<std::size_t>(matches12[k])] = 0;
      matches12[k] = -1;
    }
  }
  std::vector<std::pair<int, int>> out;
  for (std::size_t i1 = 0; i1 < matches12.size(); ++i1) {
    if (matches12[i1] >= 0) out.emplace_back(static_cast<int>(i1), matches12[i1]);
  }
  return out;
}

/// F12 such that x1ᵀ F12 x2 = 0 for pinhole pixels (ORB-SLAM3 ComputeF12) from world-to-camera poses and intrinsics.
///
/// T_cam1_cam2 = T_cam1_world · T_cam2_world⁻¹ = (R12, t12); F12 = K1⁻ᵀ [t12]× R12 K2⁻¹ (Hartley–Zisserman eq. 9.2
/// with the essential matrix E12 = [t12]× R12 mapping camera-2 rays to camera-1 epipolar lines).
[[nodiscard]] inline Mat3d fundamental_from_poses(const SE3d& T_cam1_world, const SE3d& T_cam2_world, const Mat3d& K1,
                                                  const Mat3d& K2) {
  const SE3d T_cam1_cam2 = T_cam1_world * T_cam2_world.inverse();
  const Mat3d R12 = T_cam1_cam2.rotation_matrix();
  const Mat3d t12x = SO3d::hat(T_cam1_cam2.translation());
  return K1.inverse().transpose() * t12x * R12 * K2.inverse();
}

/// ORB-SLAM3 CheckDistEpipolarLine: squared distance of x2 to the epipolar line of x1 (l2 = x1ᵀ F12) < 3.84 σ²(octave
/// of x2).
///
/// 3.84 = χ²(0.95, 1 dof); `sigma2` = σ²(octave of x2) = 1.2^(2·octave) (ORB-SLAM3 `mvLevelSigma2`). A degenerate line
/// (a = b = 0) fails, as ORB-SLAM3's `den == 0` test.
[[nodiscard]] inline bool epipolar_distance_ok(const Vec2d& x1, const Vec2d& x2, const Mat3d& F12, double sigma2) {
  const double a = x1.x() * F12(0, 0) + x1.y() * F12(1, 0) + F12(2, 0);
  const double b = x1.x() * F12(0, 1) + x1.y() * F12(1, 1) + F12(2, 1);
  const double c = x1.x() * F12(0, 2) + x1.y() * F12(1, 2) + F12(2, 2);
  const double num = a * x2.x() + b * x2.y() + c;
  const double den = a * a + b * b;
  if (den == 0.0) return false;
  return num * num / den < 3.84 * sigma2;
}

FLOWSLAM_END_NAMESPACE

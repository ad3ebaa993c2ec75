// SPDX-License-Identifier: BSD-3-Clause
// flowslam/map: the keyframe database — the vocabulary's inverted index over one map's keyframes, and ORB-SLAM3's
// relocalization query (KeyFrameDatabase::DetectRelocalizationCandidates, spec §6.5).
#pragma once

#include <algorithm>
#include <unordered_map>
#include <utility>
#include <vector>

#include "flowslam/features/vocabulary.hpp"
#include "flowslam/map/keyframe.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

class Map;

/// Word → keyframes holding it. Keyframes are added once their bag of words exists; erased ones are skipped at query
/// time (and dropped by erase()).
class KeyFrameDatabase {
 public:
  void add(const KeyFrame& kf) {
    for (const auto& [word, weight] : kf.data->bow) index_[word].push_back(kf.id);
  }
  void erase(const KeyFrame& kf) {
    for (const auto& [word, weight] : kf.data->bow) {
      auto it = index_.find(word);
      if (it == index_.end()) continue;
      auto& list = it->second;
      list.erase(std::remove(list.begin(), list.end(), kf.id), list.end());
    }
  }
  void clear() { index_.clear(); }

  /// ORB-SLAM3 DetectRelocalizationCandidates: keyframes sharing a word with `bow`; those with more than 0.8 × the
  /// most common words are scored; each one's score is accumulated with its 10 best covisibles that were scored too,
  /// the group represented by its best-scoring member; groups above 0.75 × the best accumulated score are returned
  /// (representatives, best first). `keyframe(id)` gives access to the keyframes (bad ones are skipped).
  template <class KeyFrameAccess>
  [[nodiscard]] std::vector<KeyFrameId> relocalization_candidates(const BowVector& bow, const Vocabulary& vocabulary,
                                                                  KeyFrameAccess&& keyframe) const {
    std::unordered_map<KeyFrameId, int> common;
    for (const auto& [word, weight] : bow) {
      const auto it = index_.find(word);
      if (it == index_.end()) continue;
      for (const KeyFrameId k : it->second) {
        if (!keyframe(k).bad) ++common[k];
      }
    }
    if (common.empty()) return {};
    int max_common = 0;
    for (const auto& [k, n] : common) max_common = std::max(max_common, n);
    const double min_common = 0.8 * max_common;
    std::unordered_map<KeyFrameId, double> score;
    for (const auto& [k, n] : common) {
      if (n > min_common) score[k] = vocabulary.score(bow, keyframe(k).data->bow);
    }
    std::vector<std::pair<double, KeyFrameId>> groups;
    double best_acc = 0.0;
    for (const auto& [k, s] : score) {
      double acc = s, best = s;
      KeyFrameId best_kf = k;
      for (const KeyFrameId n : keyframe(k).best_covisibles(10)) {
        const auto it = score.find(n);
        if (it == score.end()) continue;
        acc += it->second;
        if (it->second > best) {
          best = it->second;
          best_kf = n;
        }
      }
      groups.emplace_back(acc, best_kf);
      best_acc = std::max(best_acc, acc);
    }
    std::sort(groups.begin(), groups.end(),
              [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    std::vector<KeyFrameId> out;
    for (const auto& [acc, k] : groups) {
      if (acc <= 0.75 * best_acc) break;
      if (std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
    }
    return out;
  }

  /// ORB-SLAM3 DetectNBestCandidates (loop part; spec §8.1): keyframes sharing a word with `bow` that are not
  /// `excluded(id)` (the query keyframe and its covisibles); those with more than 0.8 × the most common words are
  /// scored; each one's score is accumulated with its 10 best covisibles that were scored too, the group represented
  /// by its best-scoring member; the `n` best distinct representatives by accumulated score (ties by id), no minimum
  /// score. Deviation: ORB-SLAM3 adds the stale score of a covisible that shares words but was not scored in this
  /// query; here only this query's scores count (as relocalization_candidates).
  template <class KeyFrameAccess, class Excluded>
  [[nodiscard]] std::vector<KeyFrameId> loop_candidates(const BowVector& bow, const Vocabulary& vocabulary,
                                                        KeyFrameAccess&& keyframe, Excluded&& excluded,
                                                        std::size_t n = 3) const {
    std::unordered_map<KeyFrameId, int> common;
    for (const auto& [word, weight] : bow) {
      const auto it = index_.find(word);
      if (it == index_.end()) continue;
      for (const KeyFrameId k : it->second) {
        if (!keyframe(k).bad && !excluded(k)) ++common[k];
      }
    }
    if (common.empty()) return {};
    int max_common = 0;
    for (const auto& [k, c] : common) max_common = std::max(max_common, c);
    const int min_common = static_cast<int>(0.8f * static_cast<float>(max_common));  // ORB-SLAM3: int(max · 0.8f)
    std::unordered_map<KeyFrameId, double> score;
    for (const auto& [k, c] : common) {
      if (c > min_common) score[k] = vocabulary.score(bow, keyframe(k).data->bow);
    }
    std::vector<std::pair<double, KeyFrameId>> groups;
    for (const auto& [k, s] : score) {
      double acc = s, best = s;
      KeyFrameId best_kf = k;
      for (const KeyFrameId nb : keyframe(k).best_covisibles(10)) {
        const auto it = score.find(nb);
        if (it == score.end()) continue;
        acc += it->second;
        if (it->second > best) {
          best = it->second;
          best_kf = nb;
        }
      }
      groups.emplace_back(acc, best_kf);
    }
    std::sort(groups.begin(), groups.end(),
              [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    std::vector<KeyFrameId> out;
    for (const auto& [acc, k] : groups) {
      if (out.size() >= n) break;
      if (keyframe(k).bad || std::find(out.begin(), out.end(), k) != out.end()) continue;
      out.push_back(k);
    }
    return out;
  }

 private:
  std::unordered_map<WordId, std::vector<KeyFrameId>> index_;
};

FLOWSLAM_END_NAMESPACE

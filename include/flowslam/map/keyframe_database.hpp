// SPDX-License-Identifier: BSD-3-Clause
// flowslam/map: the keyframe database — the vocabulary's inverted index over one map's keyframes, and ORB-SLAM3's
// relocalization and loop queries (KeyFrameDatabase::DetectRelocalizationCandidates, DetectNBestCandidates; spec §6.5,
// §8.1).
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

  /// ORB-SLAM3 DetectRelocalizationCandidates (spec §6.5): the candidate groups (below); those above 0.75 × the best
  /// accumulated score are returned (representatives, best first). `keyframe(id)` gives access to the keyframes (bad
  /// ones are skipped).
  template <class KeyFrameAccess>
  [[nodiscard]] std::vector<KeyFrameId> relocalization_candidates(const BowVector& bow, const Vocabulary& vocabulary,
                                                                  KeyFrameAccess&& keyframe) const {
    const auto groups = scored_groups(bow, vocabulary, keyframe, [](KeyFrameId) { return false; });
    std::vector<KeyFrameId> out;
    if (groups.empty()) return out;
    const double best_acc = groups.front().first;
    for (const auto& [acc, k] : groups) {
      if (acc <= 0.75 * best_acc) break;
      if (std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
    }
    return out;
  }

  /// ORB-SLAM3 DetectNBestCandidates (loop part; spec §8.1): the candidate groups (below) of the keyframes that are not
  /// `excluded(id)` (the query keyframe and its covisibles); the `n` best distinct representatives by accumulated
  /// score, no minimum score.
  template <class KeyFrameAccess, class Excluded>
  [[nodiscard]] std::vector<KeyFrameId> loop_candidates(const BowVector& bow, const Vocabulary& vocabulary,
                                                        KeyFrameAccess&& keyframe, Excluded&& excluded,
                                                        std::size_t n = 3) const {
    std::vector<KeyFrameId> out;
    for (const auto& [acc, k] : scored_groups(bow, vocabulary, keyframe, excluded)) {
      if (out.size() >= n) break;
      if (keyframe(k).bad || std::find(out.begin(), out.end(), k) != out.end()) continue;
      out.push_back(k);
    }
    return out;
  }

 private:
  /// The query both detections share: keyframes sharing a word with `bow` (not bad, not `excluded`); those whose
  /// shared words exceed 0.8 × the best are scored; each score is accumulated with the scores of its 10 best
  /// covisibles, the group represented by its best-scoring member. Returns (accumulated score, representative), best
  /// first (ties by id).
  ///
  /// Deviation: ORB-SLAM3 compares raw shared-word counts. Monocular initialization extracts 5 × the features
  /// (ORB-SLAM3's mpIniORBextractor), so the two initial keyframes hold ~4× the words of any other; with our
  /// 10⁵-word vocabulary they then share the most words with every query, and on tartan-like easy_00 they were the
  /// only relocalization candidates from frame ~40 on (a 1-frame blackout at frame 100 never relocalized). Here the
  /// count is divided by the smaller of the two word sets (the overlap coefficient), which equals ORB-SLAM3's ranking
  /// between keyframes of the same size. A further difference: only this query's scores are accumulated (ORB-SLAM3
  /// adds a stale score of a covisible that shares words but was not scored).
  template <class KeyFrameAccess, class Excluded>
  [[nodiscard]] std::vector<std::pair<double, KeyFrameId>> scored_groups(const BowVector& bow,
                                                                         const Vocabulary& vocabulary,
                                                                         const KeyFrameAccess& keyframe,
                                                                         const Excluded& excluded) const {
    std::unordered_map<KeyFrameId, int> common;
    for (const auto& [word, weight] : bow) {
      const auto it = index_.find(word);
      if (it == index_.end()) continue;
      for (const KeyFrameId k : it->second) {
        if (!keyframe(k).bad && !excluded(k)) ++common[k];
      }
    }
    std::vector<std::pair<double, KeyFrameId>> groups;
    if (common.empty()) return groups;
    std::unordered_map<KeyFrameId, double> overlap;
    double max_overlap = 0.0;
    for (const auto& [k, c] : common) {
      const std::size_t words = std::max(bow.size(), keyframe(k).data->bow.size());
      overlap[k] = static_cast<double>(c) / static_cast<double>(std::max<std::size_t>(words, 1));
      max_overlap = std::max(max_overlap, overlap[k]);
    }
    std::unordered_map<KeyFrameId, double> score;
    for (const auto& [k, o] : overlap) {
      if (o > 0.8 * max_overlap) score[k] = vocabulary.score(bow, keyframe(k).data->bow);
    }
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
    return groups;
  }

  std::unordered_map<WordId, std::vector<KeyFrameId>> index_;
};

FLOWSLAM_END_NAMESPACE

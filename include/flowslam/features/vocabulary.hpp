// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: a DBoW2-style bag-of-words vocabulary on 256-bit descriptors (training, tf-idf, DBoW2 text I/O).
//
// The vocabulary is a tree of branching k and depth L built by hierarchical k-medians on binary descriptors
// (Nistér & Stewénius 2006, "Scalable recognition with a vocabulary tree"; Gálvez-López & Tardós 2012, DBoW2).
// Its leaves are the words. Node 0 is the root (no descriptor); words are numbered in node order of the leaves,
// which is what DBoW2's `loadFromTextFile` does, so word ids of a loaded `ORBvoc.txt` equal ORB-SLAM3's.
//
// DBoW2 text format (`TemplatedVocabulary::saveToTextFile` / `loadFromTextFile`, as in ORB-SLAM3's `ORBvoc.txt`):
//   line 1:   "k L scoring weighting"  (ints; DBoW2 enums: scoring L1_NORM = 0 ... DOT_PRODUCT = 5;
//                                       weighting TF_IDF = 0, TF = 1, IDF = 2, BINARY = 3)
//   line i+1: node i (i = 1, 2, ...; ids are implicit, by line order; the root is not written):
//             "parent_id is_leaf d0 d1 ... d31 weight"  — parent id < i, is_leaf 0/1, the 32 descriptor bytes in
//             decimal (OpenCV byte order, FORB::toString), the node weight (the idf for a TF_IDF leaf, 0 for inner
//             nodes). DBoW2 writes a double space before the weight; any run of blanks separates fields here.
// Blank lines are skipped (DBoW2's loop would read a trailing blank line as a bogus node). Every malformed line
// raises flowslam::ParseError "FILE:LINE: message".
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <utility>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/features/descriptor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Index of a word (a leaf), 0 … size()−1.
using WordId = std::uint32_t;
/// Index of a tree node, 0 (root) … node_count()−1.
using NodeId = std::uint32_t;

/// Word weighting (DBoW2 `WeightingType`; the numeric values are those of the text format).
enum class WeightingType : int { kTfIdf = 0, kTf = 1, kIdf = 2, kBinary = 3 };
/// Scoring (DBoW2 `ScoringType`); only L1 is implemented — what ORB-SLAM3 uses (`ORBvoc.txt` header "10 6 0 0").
enum class ScoringType : int { kL1Norm = 0, kL2Norm = 1, kChiSquare = 2, kKl = 3, kBhattacharyya = 4, kDotProduct = 5 };

/// Bag-of-words vector: word → weight (ordered by word, as DBoW2's `BowVector`).
using BowVector = std::map<WordId, double>;
/// Direct index: node at level L − levelsup → indices of the features under it (DBoW2's `FeatureVector`; ORB-SLAM3
/// matches by bag-of-words node by node).
using FeatureVector = std::map<NodeId, std::vector<std::uint32_t>>;

/// L1 similarity s(a, b) = 1 − ½ ‖a/|a|₁ − b/|b|₁‖₁ ∈ [0, 1] (Nistér & Stewénius 2006, eq. 5 with L1; DBoW2
/// `L1Scoring`, used by ORB-SLAM3). 0 when either vector is empty or zero.
[[nodiscard]] inline double bow_l1_score(const BowVector& a, const BowVector& b) {
  double na = 0.0;
  double nb = 0.0;
  for (const auto& [w, v] : a) na += std::abs(v);
  for (const auto& [w, v] : b) nb += std::abs(v);
  if (na <= 0.0 || nb <= 0.0) return 0.0;
  double sum = 0.0;
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() || ib != b.end()) {
    if (ib == b.end() || (ia != a.end() && ia->first < ib->first)) {
      sum += std::abs(ia->second / na);
      ++ia;
    } else if (ia == a.end() || ib->first < ia->first) {
      sum += std::abs(ib->second / nb);
      ++ib;
    } else {
      sum += std::abs(ia->second / na - ib->second / nb);
      ++ia;
      ++ib;
    }
  }
  return std::clamp(1.0 - 0.5 * sum, 0.0, 1.0);
}

/// Training parameters.
struct VocabularyParams {
  int branching = 10;  ///< k (ORB-SLAM3's ORBvoc.txt: 10).
  int depth = 6;       ///< L, levels below the root (ORB-SLAM3's ORBvoc.txt: 6).
  WeightingType weighting = WeightingType::kTfIdf;
  ScoringType scoring = ScoringType::kL1Norm;  ///< Only kL1Norm is supported.
  std::uint64_t seed = 0;                      ///< Seed of the std::mt19937_64 used by k-means++.
  int max_iterations = 100;                    ///< Cap on k-medians iterations per node (DBoW2: until stable).
};

/// A hierarchical bag-of-words vocabulary on 256-bit descriptors.
class Vocabulary {
 public:
  Vocabulary() = default;

  /// Trains on the descriptors of a set of images (one vector per image; the image grouping defines the idf).
  /// Per node: k-means++ seeding (Arthur & Vassilvitskii 2007) with D² sampling drawn from a seeded
  /// std::mt19937_64 by integer arithmetic (deterministic on every platform), then k-medians iterations: assign
  /// to the nearest centre by Hamming distance (ties → lowest index), each centre bit = majority of its cluster's
  /// bits (ties → 0), until no assignment changes. A node with ≤ k descriptors gets one child per descriptor
  /// (as DBoW2); clusters of one descriptor are not split further. idf(w) = ln(N / n_w), n_w = number of training
  /// images with at least one descriptor transformed to w (DBoW2 `setNodeWeights`); a word no training image
  /// reaches gets ln(N) (as if seen once). Throws Error when there is no descriptor or the parameters are invalid.
  [[nodiscard]] static Vocabulary train(const std::vector<std::vector<Descriptor>>& images,
                                        const VocabularyParams& params);

  /// Loads the DBoW2 text format (see the file comment). Throws ParseError "FILE:LINE: ..." on malformed input,
  /// Error when the file cannot be opened.
  [[nodiscard]] static Vocabulary load_text(const std::string& path);
  /// Writes the DBoW2 text format; weights are written in shortest round-trip form, so load_text(save_text(v)) == v.
  void save_text(const std::string& path) const;

  /// Compact binary cache: magic "FSVOCAB\0", uint32 version (1), uint32 byte-order mark 0x01020304, int32 k, L,
  /// scoring, weighting, uint32 node count (root included), then per node after the root: int32 parent,
  /// uint8 is_leaf, 32 descriptor bytes, float64 weight; then a uint64 FNV-1a checksum of everything before it.
  /// Host byte order (the mark rejects a foreign one). load_binary validates size, header, checksum and the tree.
  void save_binary(const std::string& path) const;
  [[nodiscard]] static Vocabulary load_binary(const std::string& path);
  /// Loads `cache_path` when it is a valid binary cache; otherwise loads `text_path` and (re)writes the cache.
  /// The cache is not checked against the text file's contents: delete it when the text file changes.
  [[nodiscard]] static Vocabulary load_cached(const std::string& text_path, const std::string& cache_path);
  /// What the programs' --vocabulary takes: a DBoW2 text file (`.txt`, e.g. ORB-SLAM3's ORBvoc.txt, cached beside it
  /// as `.txt.fsvoc`) or a binary cache (anything else).
  [[nodiscard]] static Vocabulary load_file(const std::string& path);

  [[nodiscard]] int branching() const noexcept { return k_; }
  [[nodiscard]] int depth() const noexcept { return depth_; }
  [[nodiscard]] WeightingType weighting() const noexcept { return weighting_; }
  [[nodiscard]] ScoringType scoring() const noexcept { return scoring_; }
  /// Number of words (leaves).
  [[nodiscard]] std::size_t size() const noexcept { return node_of_word_.size(); }
  [[nodiscard]] bool empty() const noexcept { return node_of_word_.empty(); }
  /// Number of nodes, root included.
  [[nodiscard]] std::size_t node_count() const noexcept { return parent_.size(); }

  [[nodiscard]] double word_weight(WordId w) const { return weight_.at(node_of_word_.at(w)); }
  [[nodiscard]] const Descriptor& word_descriptor(WordId w) const { return descriptor_.at(node_of_word_.at(w)); }
  [[nodiscard]] NodeId word_node(WordId w) const { return node_of_word_.at(w); }
  /// Depth of a node (root 0, its children 1, …).
  [[nodiscard]] int node_depth(NodeId n) const { return depth_of_.at(n); }
  /// The ancestor of word w's leaf at depth L − levelsup (the root when ≤ 0; the leaf itself when the leaf is
  /// shallower): the node transform() files w's features under in the FeatureVector.
  [[nodiscard]] NodeId parent_node(WordId w, int levelsup) const;

  /// The word of one descriptor (greedy descent: nearest child by Hamming distance at each level, ties → first).
  [[nodiscard]] WordId transform(const Descriptor& d) const;
  /// Word, its weight and the node at depth L − levelsup on the descent path (see parent_node).
  void transform(const Descriptor& d, WordId& word, double& weight, NodeId& node_at_level, int levelsup) const;
  /// Bag-of-words and direct index of an image (DBoW2 `transform(features, v, fv, levelsup)`): TF / TF_IDF add the
  /// word weight per feature, IDF / BINARY once per word; features of weight-0 words are left out of both; the
  /// BowVector is then L1-normalised.
  void transform(const std::vector<Descriptor>& features, BowVector& bow, FeatureVector& fv, int levelsup) const;
  [[nodiscard]] BowVector transform(const std::vector<Descriptor>& features) const;

  /// L1 score (bow_l1_score).
  [[nodiscard]] double score(const BowVector& a, const BowVector& b) const { return bow_l1_score(a, b); }

  friend bool operator==(const Vocabulary& a, const Vocabulary& b) {
    return a.k_ == b.k_ && a.depth_ == b.depth_ && a.weighting_ == b.weighting_ && a.scoring_ == b.scoring_ &&
           a.parent_ == b.parent_ && a.is_leaf_ == b.is_leaf_ && a.descriptor_ == b.descriptor_ && a.weight_ == b.weight_;
  }

 private:
  // Starts an empty tree (the root only).
  void reset(int k, int depth, WeightingType weighting, ScoringType scoring);
  // Reserves room for n nodes in total.
  void reserve(std::size_t n) {
    parent_.reserve(n);
    is_leaf_.reserve(n);
    depth_of_.reserve(n);
    descriptor_.reserve(n);
    weight_.reserve(n);
  }
  // Appends a node; returns an error message (empty when valid).
  [[nodiscard]] std::string append_node(std::int64_t parent, bool leaf, const Descriptor& d, double weight);
  // Builds the child lists and word numbering; returns the id of an inner node without children or with more
  // than k children, or −1 when the tree is valid.
  [[nodiscard]] std::int64_t finish();
  // Validates header values; returns an error message (empty when valid).
  [[nodiscard]] static std::string check_header(std::int64_t k, std::int64_t depth, std::int64_t scoring,
                                                std::int64_t weighting);
  void train_node(NodeId node, const std::vector<Descriptor>& all, const std::vector<std::uint32_t>& members,
                  int level, const VocabularyParams& params, std::mt19937_64& rng);
  [[nodiscard]] std::vector<std::uint8_t> binary_bytes() const;

  int k_ = 0;
  int depth_ = 0;
  WeightingType weighting_ = WeightingType::kTfIdf;
  ScoringType scoring_ = ScoringType::kL1Norm;
  std::vector<std::int32_t> parent_;     // parent_[0] = −1 (root)
  std::vector<std::uint8_t> is_leaf_;    // as flagged in the file / by training
  std::vector<std::int32_t> depth_of_;   // depth of each node
  std::vector<Descriptor> descriptor_;   // the root's is zero
  std::vector<double> weight_;
  std::vector<std::uint32_t> child_begin_;  // CSR: children of n are children_[child_begin_[n] .. child_begin_[n+1])
  std::vector<NodeId> children_;
  std::vector<std::int32_t> word_of_node_;  // −1 for inner nodes
  std::vector<NodeId> node_of_word_;
};

namespace detail {

/// Reads a whole file; throws Error naming it when it cannot be read.
[[nodiscard]] inline std::string read_vocabulary_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw Error(path + ": cannot open vocabulary file");
  const std::streamoff size = in.tellg();
  if (size < 0) throw Error(path + ": cannot determine the size of the vocabulary file");
  std::string data(static_cast<std::size_t>(size), '\0');
  in.seekg(0);
  in.read(data.data(), static_cast<std::streamsize>(size));
  if (!in) throw Error(path + ": error while reading vocabulary file");
  return data;
}

/// Splits a line into blank-separated tokens (space, tab, CR).
inline void split_tokens(std::string_view line, std::vector<std::string_view>& tokens) {
  tokens.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
    if (i > start) tokens.push_back(line.substr(start, i - start));
  }
}

template <class T>
[[nodiscard]] inline bool parse_number(std::string_view s, T& value) {
  const char* first = s.data();
  const char* last = s.data() + s.size();
  if constexpr (std::is_floating_point_v<T>) {
    if (first != last && *first == '+') ++first;  // from_chars rejects a leading '+'
  }
  const auto [ptr, ec] = std::from_chars(first, last, value);
  return ec == std::errc() && ptr == last;
}

/// FNV-1a, 64 bits (Fowler–Noll–Vo; offset basis and prime from the reference definition).
[[nodiscard]] inline std::uint64_t fnv1a64(const std::uint8_t* data, std::size_t n) {
  std::uint64_t h = 14695981039346656037ULL;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= data[i];
    h *= 1099511628211ULL;
  }
  return h;
}

inline constexpr char kVocabularyMagic[8] = {'F', 'S', 'V', 'O', 'C', 'A', 'B', '\0'};
inline constexpr std::uint32_t kVocabularyBinaryVersion = 1;
inline constexpr std::uint32_t kByteOrderMark = 0x01020304U;
inline constexpr std::size_t kBinaryHeaderBytes = 8 + 4 + 4 + 4 * 4 + 4;
inline constexpr std::size_t kBinaryNodeBytes = 4 + 1 + kDescriptorBytes + 8;

inline void put_bytes(std::vector<std::uint8_t>& out, const void* data, std::size_t n) {
  const std::size_t at = out.size();
  out.resize(at + n);
  std::memcpy(out.data() + at, data, n);
}
template <class T>
inline void put_pod(std::vector<std::uint8_t>& out, const T& v) {
  put_bytes(out, &v, sizeof(T));
}
template <class T>
[[nodiscard]] inline T get_pod(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

}  // namespace detail

inline void Vocabulary::reset(int k, int depth, WeightingType weighting, ScoringType scoring) {
  k_ = k;
  depth_ = depth;
  weighting_ = weighting;
  scoring_ = scoring;
  parent_.assign(1, -1);
  is_leaf_.assign(1, 0);
  depth_of_.assign(1, 0);
  descriptor_.assign(1, Descriptor{});
  weight_.assign(1, 0.0);
  child_begin_.clear();
  children_.clear();
  word_of_node_.clear();
  node_of_word_.clear();
}

inline std::string Vocabulary::check_header(std::int64_t k, std::int64_t depth, std::int64_t scoring,
                                            std::int64_t weighting) {
  // DBoW2 loadFromTextFile accepts k ≤ 20, 1 ≤ L ≤ 10, scoring ≤ 5, weighting ≤ 3.
  if (k < 2 || k > 20) return "branching factor k = " + std::to_string(k) + " outside [2, 20]";
  if (depth < 1 || depth > 10) return "depth L = " + std::to_string(depth) + " outside [1, 10]";
  if (scoring < 0 || scoring > 5) return "scoring type " + std::to_string(scoring) + " outside [0, 5]";
  if (scoring != 0) return "scoring type " + std::to_string(scoring) + " not supported (only L1_NORM = 0)";
  if (weighting < 0 || weighting > 3) return "weighting type " + std::to_string(weighting) + " outside [0, 3]";
  return {};
}

inline std::string Vocabulary::append_node(std::int64_t parent, bool leaf, const Descriptor& d, double weight) {
  const auto id = static_cast<std::int64_t>(parent_.size());
  if (id > std::numeric_limits<std::int32_t>::max()) return "too many nodes";
  if (parent < 0 || parent >= id) {
    return "parent id " + std::to_string(parent) + " of node " + std::to_string(id) + " is not an earlier node";
  }
  const auto p = static_cast<std::size_t>(parent);
  if (is_leaf_[p] != 0) return "parent " + std::to_string(parent) + " of node " + std::to_string(id) + " is a leaf";
  const int node_depth = depth_of_[p] + 1;
  if (node_depth > depth_) {
    return "node " + std::to_string(id) + " is at depth " + std::to_string(node_depth) + " > L = " +
           std::to_string(depth_);
  }
  if (!std::isfinite(weight) || weight < 0.0) return "weight must be finite and non-negative";
  parent_.push_back(static_cast<std::int32_t>(parent));
  is_leaf_.push_back(leaf ? 1 : 0);
  depth_of_.push_back(node_depth);
  descriptor_.push_back(d);
  weight_.push_back(weight);
  return {};
}

inline std::int64_t Vocabulary::finish() {
  const std::size_t n = parent_.size();
  child_begin_.assign(n + 1, 0);
  for (std::size_t i = 1; i < n; ++i) ++child_begin_[static_cast<std::size_t>(parent_[i]) + 1];
  for (std::size_t i = 0; i < n; ++i) child_begin_[i + 1] += child_begin_[i];
  children_.assign(n > 0 ? n - 1 : 0, 0);
  std::vector<std::uint32_t> fill(child_begin_.begin(), child_begin_.end() - 1);
  for (std::size_t i = 1; i < n; ++i) children_[fill[static_cast<std::size_t>(parent_[i])]++] = static_cast<NodeId>(i);
  word_of_node_.assign(n, -1);
  node_of_word_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t nchildren = child_begin_[i + 1] - child_begin_[i];
    if (is_leaf_[i] == 0 && nchildren == 0) return static_cast<std::int64_t>(i);  // includes a childless root
    if (nchildren > static_cast<std::uint32_t>(k_)) return static_cast<std::int64_t>(i);
    if (is_leaf_[i] != 0) {
      word_of_node_[i] = static_cast<std::int32_t>(node_of_word_.size());
      node_of_word_.push_back(static_cast<NodeId>(i));
    }
  }
  return -1;
}

inline Vocabulary Vocabulary::train(const std::vector<std::vector<Descriptor>>& images, const VocabularyParams& params) {
  if (const std::string e = check_header(params.branching, params.depth, static_cast<int>(params.scoring),
                                         static_cast<int>(params.weighting));
      !e.empty()) {
    throw Error("Vocabulary::train: " + e);
  }
  if (params.max_iterations < 1) throw Error("Vocabulary::train: max_iterations must be >= 1");
  std::vector<Descriptor> all;
  for (const auto& img : images) all.insert(all.end(), img.begin(), img.end());
  if (all.empty()) throw Error("Vocabulary::train: no training descriptors");
  if (all.size() > std::numeric_limits<std::uint32_t>::max()) throw Error("Vocabulary::train: too many descriptors");

  Vocabulary voc;
  voc.reset(params.branching, params.depth, params.weighting, params.scoring);
  std::mt19937_64 rng(params.seed);
  std::vector<std::uint32_t> members(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) members[i] = static_cast<std::uint32_t>(i);
  voc.train_node(0, all, members, 0, params, rng);
  FLOWSLAM_ASSERT(voc.finish() < 0, "Vocabulary::train built an inconsistent tree");

  // Weights: TF and BINARY weigh every word 1; IDF and TF_IDF use idf = ln(N / n_w) (DBoW2 setNodeWeights).
  const bool use_idf = params.weighting == WeightingType::kTfIdf || params.weighting == WeightingType::kIdf;
  std::vector<std::uint32_t> images_with_word(voc.size(), 0);
  std::vector<std::uint32_t> last_image(voc.size(), std::numeric_limits<std::uint32_t>::max());
  for (std::size_t i = 0; i < images.size(); ++i) {
    for (const Descriptor& d : images[i]) {
      const WordId w = voc.transform(d);
      if (last_image[w] != i) {
        last_image[w] = static_cast<std::uint32_t>(i);
        ++images_with_word[w];
      }
    }
  }
  const double n_images = static_cast<double>(images.size());
  for (WordId w = 0; w < voc.size(); ++w) {
    const double n_w = std::max<double>(1.0, images_with_word[w]);
    voc.weight_[voc.node_of_word_[w]] = use_idf ? std::log(n_images / n_w) : 1.0;
  }
  return voc;
}

inline void Vocabulary::train_node(NodeId node, const std::vector<Descriptor>& all,
                                   const std::vector<std::uint32_t>& members, int level,
                                   const VocabularyParams& params, std::mt19937_64& rng) {
  const auto k = static_cast<std::size_t>(params.branching);
  std::vector<Descriptor> centres;
  std::vector<std::vector<std::uint32_t>> clusters;
  if (members.size() <= k) {
    // As DBoW2: few descriptors, one child each.
    for (const std::uint32_t m : members) {
      centres.push_back(all[m]);
      clusters.push_back({m});
    }
  } else {
    // k-means++ seeding with D² sampling; integer draws keep it identical across standard libraries.
    std::vector<std::uint64_t> d2(members.size(), std::numeric_limits<std::uint64_t>::max());
    centres.push_back(all[members[rng() % members.size()]]);
    while (centres.size() < k) {
      std::uint64_t total = 0;
      for (std::size_t i = 0; i < members.size(); ++i) {
        const auto d = static_cast<std::uint64_t>(hamming_distance(all[members[i]], centres.back()));
        d2[i] = std::min(d2[i], d * d);
        total += d2[i];
      }
      if (total == 0) break;  // fewer distinct descriptors than k
      std::uint64_t r = rng() % total;
      std::size_t pick = 0;
      while (r >= d2[pick]) {
        r -= d2[pick];
        ++pick;
      }
      centres.push_back(all[members[pick]]);
    }
    // k-medians iterations.
    const std::size_t nc = centres.size();
    std::vector<std::uint32_t> assign(members.size(), std::numeric_limits<std::uint32_t>::max());
    std::vector<std::array<std::uint32_t, kDescriptorBits>> counts(nc);
    std::vector<std::uint32_t> sizes(nc);
    for (int iter = 0; iter < params.max_iterations; ++iter) {
      bool changed = false;
      for (std::size_t i = 0; i < members.size(); ++i) {
        std::uint32_t best = 0;
        int best_d = hamming_distance(all[members[i]], centres[0]);
        for (std::size_t c = 1; c < nc; ++c) {
          const int d = hamming_distance(all[members[i]], centres[c]);
          if (d < best_d) {
            best_d = d;
            best = static_cast<std::uint32_t>(c);
          }
        }
        if (assign[i] != best) {
          assign[i] = best;
          changed = true;
        }
      }
      if (!changed) break;
      for (auto& c : counts) c.fill(0);
      std::fill(sizes.begin(), sizes.end(), 0U);
      for (std::size_t i = 0; i < members.size(); ++i) {
        const Descriptor& d = all[members[i]];
        auto& cnt = counts[assign[i]];
        ++sizes[assign[i]];
        for (int b = 0; b < kDescriptorBits; ++b) cnt[static_cast<std::size_t>(b)] += d.bit(b) ? 1U : 0U;
      }
      for (std::size_t c = 0; c < nc; ++c) {
        if (sizes[c] == 0) continue;  // an empty cluster keeps its centre
        for (int b = 0; b < kDescriptorBits; ++b) centres[c].set_bit(b, 2 * counts[c][static_cast<std::size_t>(b)] > sizes[c]);
      }
    }
    clusters.assign(nc, {});
    for (std::size_t i = 0; i < members.size(); ++i) clusters[assign[i]].push_back(members[i]);
    // Drop empty clusters (their centres would be words no descriptor reaches).
    std::size_t out = 0;
    for (std::size_t c = 0; c < nc; ++c) {
      if (clusters[c].empty()) continue;
      if (out != c) {  // no self-move: it would empty the cluster
        centres[out] = centres[c];
        clusters[out] = std::move(clusters[c]);
      }
      ++out;
    }
    centres.resize(out);
    clusters.resize(out);
  }
  // Children are contiguous, then each is split depth-first (DBoW2's HKmeansStep order).
  const bool last_level = level + 1 >= params.depth;
  const auto first_child = static_cast<NodeId>(parent_.size());
  for (std::size_t c = 0; c < centres.size(); ++c) {
    const bool leaf = last_level || clusters[c].size() <= 1;
    const std::string e = append_node(node, leaf, centres[c], 0.0);
    FLOWSLAM_ASSERT(e.empty(), "Vocabulary::train: append_node failed");
  }
  for (std::size_t c = 0; c < centres.size(); ++c) {
    const auto child = static_cast<NodeId>(first_child + c);
    if (is_leaf_[child] == 0) train_node(child, all, clusters[c], level + 1, params, rng);
  }
}

inline NodeId Vocabulary::parent_node(WordId w, int levelsup) const {
  NodeId n = node_of_word_.at(w);
  const int target = depth_ - levelsup;
  if (target <= 0) return 0;
  while (depth_of_[n] > target) n = static_cast<NodeId>(parent_[n]);
  return n;
}

inline void Vocabulary::transform(const Descriptor& d, WordId& word, double& weight, NodeId& node_at_level,
                                  int levelsup) const {
  if (empty()) throw Error("Vocabulary::transform: the vocabulary is empty");
  const int target = depth_ - levelsup;
  NodeId n = 0;
  node_at_level = 0;
  int level = 0;
  while (word_of_node_[n] < 0) {
    const std::uint32_t b = child_begin_[n];
    const std::uint32_t e = child_begin_[n + 1];
    NodeId best = children_[b];
    int best_d = hamming_distance(d, descriptor_[best]);
    for (std::uint32_t c = b + 1; c < e; ++c) {
      const int dist = hamming_distance(d, descriptor_[children_[c]]);
      if (dist < best_d) {
        best_d = dist;
        best = children_[c];
      }
    }
    n = best;
    ++level;
    if (level <= target) node_at_level = n;
  }
  word = static_cast<WordId>(word_of_node_[n]);
  weight = weight_[n];
}

inline WordId Vocabulary::transform(const Descriptor& d) const {
  WordId w = 0;
  double weight = 0.0;
  NodeId n = 0;
  transform(d, w, weight, n, 0);
  return w;
}

inline void Vocabulary::transform(const std::vector<Descriptor>& features, BowVector& bow, FeatureVector& fv,
                                  int levelsup) const {
  bow.clear();
  fv.clear();
  const bool once_per_word = weighting_ == WeightingType::kIdf || weighting_ == WeightingType::kBinary;
  for (std::size_t i = 0; i < features.size(); ++i) {
    WordId w = 0;
    double weight = 0.0;
    NodeId n = 0;
    transform(features[i], w, weight, n, levelsup);
    if (weight <= 0.0) continue;
    if (once_per_word) {
      bow.emplace(w, weight);
    } else {
      bow[w] += weight;
    }
    fv[n].push_back(static_cast<std::uint32_t>(i));
  }
  double norm = 0.0;
  for (const auto& [w, v] : bow) norm += std::abs(v);
  if (norm > 0.0) {
    for (auto& [w, v] : bow) v /= norm;
  }
}

inline BowVector Vocabulary::transform(const std::vector<Descriptor>& features) const {
  BowVector bow;
  FeatureVector fv;
  transform(features, bow, fv, 0);
  return bow;
}

inline Vocabulary Vocabulary::load_text(const std::string& path) {
  const std::string data = detail::read_vocabulary_file(path);
  Vocabulary voc;
  std::vector<std::string_view> tokens;
  tokens.reserve(40);
  std::size_t pos = 0;
  long line_no = 0;
  bool have_header = false;
  std::vector<long> line_of_node(1, 0);
  const std::string_view all(data);
  while (pos < all.size()) {
    std::size_t end = all.find('\n', pos);
    if (end == std::string_view::npos) end = all.size();
    const std::string_view line = all.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    detail::split_tokens(line, tokens);
    if (tokens.empty()) continue;
    if (!have_header) {
      if (line_no != 1) throw ParseError(path, line_no, "the header \"k L scoring weighting\" must be on line 1");
      std::int64_t h[4] = {0, 0, 0, 0};
      if (tokens.size() != 4) {
        throw ParseError(path, line_no, "header must be \"k L scoring weighting\" (4 integers), got " +
                                            std::to_string(tokens.size()) + " fields");
      }
      for (int i = 0; i < 4; ++i) {
        if (!detail::parse_number(tokens[static_cast<std::size_t>(i)], h[i])) {
          throw ParseError(path, line_no, "header field '" + std::string(tokens[static_cast<std::size_t>(i)]) +
                                              "' is not an integer");
        }
      }
      if (const std::string e = check_header(h[0], h[1], h[2], h[3]); !e.empty()) throw ParseError(path, line_no, e);
      voc.reset(static_cast<int>(h[0]), static_cast<int>(h[1]), static_cast<WeightingType>(h[3]),
                static_cast<ScoringType>(h[2]));
      // Node lines are ~100 bytes (ORBvoc.txt: 145 MB for 1.08 M nodes); a guess that avoids most regrowth.
      voc.reserve(all.size() / 90 + 2);
      line_of_node.reserve(all.size() / 90 + 2);
      have_header = true;
      continue;
    }
    constexpr std::size_t kFields = 2 + kDescriptorBytes + 1;
    if (tokens.size() != kFields) {
      throw ParseError(path, line_no, "node line must be \"parent is_leaf d0 ... d31 weight\" (35 fields), got " +
                                          std::to_string(tokens.size()));
    }
    std::int64_t parent = 0;
    if (!detail::parse_number(tokens[0], parent)) {
      throw ParseError(path, line_no, "parent id '" + std::string(tokens[0]) + "' is not an integer");
    }
    int leaf = 0;
    if (!detail::parse_number(tokens[1], leaf) || (leaf != 0 && leaf != 1)) {
      throw ParseError(path, line_no, "is_leaf '" + std::string(tokens[1]) + "' is not 0 or 1");
    }
    Descriptor d;
    for (std::size_t b = 0; b < static_cast<std::size_t>(kDescriptorBytes); ++b) {
      int v = -1;
      if (!detail::parse_number(tokens[2 + b], v) || v < 0 || v > 255) {
        throw ParseError(path, line_no, "descriptor byte " + std::to_string(b) + " '" + std::string(tokens[2 + b]) +
                                            "' is not an integer in [0, 255]");
      }
      d.bytes[b] = static_cast<std::uint8_t>(v);
    }
    double weight = 0.0;
    if (!detail::parse_number(tokens[kFields - 1], weight)) {
      throw ParseError(path, line_no, "weight '" + std::string(tokens[kFields - 1]) + "' is not a number");
    }
    if (const std::string e = voc.append_node(parent, leaf != 0, d, weight); !e.empty()) {
      throw ParseError(path, line_no, e);
    }
    line_of_node.push_back(line_no);
  }
  if (!have_header) throw ParseError(path, std::max(1L, line_no), "empty file: no \"k L scoring weighting\" header");
  if (voc.parent_.size() <= 1) throw ParseError(path, line_no, "no nodes after the header");
  if (const std::int64_t bad = voc.finish(); bad >= 0) {
    throw ParseError(path, bad == 0 ? 1L : line_of_node[static_cast<std::size_t>(bad)], "node " + std::to_string(bad) +
                                                  " is an inner node without children or has more than k children");
  }
  return voc;
}

inline void Vocabulary::save_text(const std::string& path) const {
  if (parent_.empty()) throw Error(path + ": cannot save an empty vocabulary");
  std::string out;
  out.reserve(parent_.size() * 120);
  out += std::to_string(k_) + " " + std::to_string(depth_) + " " + std::to_string(static_cast<int>(scoring_)) + " " +
         std::to_string(static_cast<int>(weighting_)) + "\n";
  char buf[64];
  for (std::size_t i = 1; i < parent_.size(); ++i) {
    out += std::to_string(parent_[i]);
    out += is_leaf_[i] != 0 ? " 1" : " 0";
    for (const std::uint8_t b : descriptor_[i].bytes) {
      out += ' ';
      out += std::to_string(static_cast<int>(b));
    }
    out += ' ';
    const auto res = std::to_chars(buf, buf + sizeof(buf), weight_[i]);  // shortest round-trip form
    out.append(buf, res.ptr);
    out += '\n';
  }
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw Error(path + ": cannot open for writing");
  f.write(out.data(), static_cast<std::streamsize>(out.size()));
  if (!f) throw Error(path + ": write failed");
}

inline std::vector<std::uint8_t> Vocabulary::binary_bytes() const {
  std::vector<std::uint8_t> out;
  out.reserve(detail::kBinaryHeaderBytes + parent_.size() * detail::kBinaryNodeBytes + 8);
  detail::put_bytes(out, detail::kVocabularyMagic, sizeof(detail::kVocabularyMagic));
  detail::put_pod(out, detail::kVocabularyBinaryVersion);
  detail::put_pod(out, detail::kByteOrderMark);
  detail::put_pod(out, static_cast<std::int32_t>(k_));
  detail::put_pod(out, static_cast<std::int32_t>(depth_));
  detail::put_pod(out, static_cast<std::int32_t>(scoring_));
  detail::put_pod(out, static_cast<std::int32_t>(weighting_));
  detail::put_pod(out, static_cast<std::uint32_t>(parent_.size()));
  for (std::size_t i = 1; i < parent_.size(); ++i) {
    detail::put_pod(out, parent_[i]);
    detail::put_pod(out, is_leaf_[i]);
    detail::put_bytes(out, descriptor_[i].bytes.data(), kDescriptorBytes);
    detail::put_pod(out, weight_[i]);
  }
  detail::put_pod(out, detail::fnv1a64(out.data(), out.size()));
  return out;
}

inline void Vocabulary::save_binary(const std::string& path) const {
  if (parent_.empty()) throw Error(path + ": cannot save an empty vocabulary");
  const std::vector<std::uint8_t> bytes = binary_bytes();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw Error(path + ": cannot open for writing");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw Error(path + ": write failed");
}

inline Vocabulary Vocabulary::load_binary(const std::string& path) {
  const std::string data = detail::read_vocabulary_file(path);
  const auto* p = reinterpret_cast<const std::uint8_t*>(data.data());
  const std::size_t n = data.size();
  const auto fail = [&](const std::string& msg) { return Error(path + ": not a valid flowslam vocabulary cache: " + msg); };
  if (n < detail::kBinaryHeaderBytes + 8) throw fail("file too short (" + std::to_string(n) + " bytes)");
  if (std::memcmp(p, detail::kVocabularyMagic, sizeof(detail::kVocabularyMagic)) != 0) throw fail("bad magic");
  const auto version = detail::get_pod<std::uint32_t>(p + 8);
  if (version != detail::kVocabularyBinaryVersion) {
    throw fail("version " + std::to_string(version) + ", expected " + std::to_string(detail::kVocabularyBinaryVersion));
  }
  if (detail::get_pod<std::uint32_t>(p + 12) != detail::kByteOrderMark) throw fail("foreign byte order");
  const auto k = detail::get_pod<std::int32_t>(p + 16);
  const auto depth = detail::get_pod<std::int32_t>(p + 20);
  const auto scoring = detail::get_pod<std::int32_t>(p + 24);
  const auto weighting = detail::get_pod<std::int32_t>(p + 28);
  const auto nodes = detail::get_pod<std::uint32_t>(p + 32);
  if (nodes < 2) throw fail("no nodes");
  const std::size_t expected = detail::kBinaryHeaderBytes + (static_cast<std::size_t>(nodes) - 1) * detail::kBinaryNodeBytes + 8;
  if (n != expected) throw fail("size " + std::to_string(n) + " bytes, expected " + std::to_string(expected));
  if (detail::get_pod<std::uint64_t>(p + n - 8) != detail::fnv1a64(p, n - 8)) throw fail("checksum mismatch");
  if (const std::string e = check_header(k, depth, scoring, weighting); !e.empty()) throw fail(e);
  Vocabulary voc;
  voc.reset(k, depth, static_cast<WeightingType>(weighting), static_cast<ScoringType>(scoring));
  voc.reserve(nodes);
  const std::uint8_t* q = p + detail::kBinaryHeaderBytes;
  for (std::uint32_t i = 1; i < nodes; ++i, q += detail::kBinaryNodeBytes) {
    const auto parent = detail::get_pod<std::int32_t>(q);
    const std::uint8_t leaf = q[4];
    if (leaf > 1) throw fail("node " + std::to_string(i) + ": is_leaf not 0 or 1");
    Descriptor d;
    std::memcpy(d.bytes.data(), q + 5, kDescriptorBytes);
    const auto weight = detail::get_pod<double>(q + 5 + kDescriptorBytes);
    if (const std::string e = voc.append_node(parent, leaf != 0, d, weight); !e.empty()) throw fail(e);
  }
  if (const std::int64_t bad = voc.finish(); bad >= 0) {
    throw fail("node " + std::to_string(bad) + " is an inner node without children or has more than k children");
  }
  return voc;
}

inline Vocabulary Vocabulary::load_file(const std::string& path) {
  if (std::filesystem::path(path).extension() == ".txt") return load_cached(path, path + ".fsvoc");
  return load_binary(path);
}

inline Vocabulary Vocabulary::load_cached(const std::string& text_path, const std::string& cache_path) {
  std::error_code ec;
  if (std::filesystem::exists(cache_path, ec)) {
    try {
      return load_binary(cache_path);
    } catch (const Error&) {
      // An invalid or stale-format cache is rebuilt from the text file below.
    }
  }
  Vocabulary voc = load_text(text_path);
  voc.save_binary(cache_path);
  return voc;
}

FLOWSLAM_END_NAMESPACE

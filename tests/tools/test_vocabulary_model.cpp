// SPDX-License-Identifier: BSD-3-Clause
// Tests: the committed vocabulary (models/vocabulary, trained by tools/flowslam_vocabulary) and a miniature file in
// ORB-SLAM3's ORBvoc.txt format through load_text and load_cached.
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"

using flowslam::BowVector;
using flowslam::Descriptor;
using flowslam::FeatureVector;
using flowslam::Vocabulary;

namespace {

namespace fs = std::filesystem;

/// The committed vocabulary and the parameters models/vocabulary/README.md documents.
const fs::path kModelPath = fs::path(FLOWSLAM_SOURCE_DIR) / "models" / "vocabulary" / "flowslam_orb_k10_L5.bin";
constexpr int kModelK = 10;
constexpr int kModelL = 5;

const Vocabulary* committed() {
  static const std::unique_ptr<Vocabulary> voc = []() -> std::unique_ptr<Vocabulary> {
    if (!fs::exists(kModelPath)) return nullptr;
    return std::make_unique<Vocabulary>(Vocabulary::load_binary(kModelPath.string()));
  }();
  return voc.get();
}

#define REQUIRE_COMMITTED_VOCABULARY(var)                                                                  \
  const Vocabulary* var##_ptr = committed();                                                               \
  if (var##_ptr == nullptr) {                                                                              \
    WARN("SKIPPED: the committed vocabulary '" << kModelPath.string()                                      \
                                               << "' is absent (train it with tools/flowslam_vocabulary, " \
                                                  "see models/vocabulary/README.md)");                     \
    return;                                                                                                \
  }                                                                                                        \
  const Vocabulary& var = *var##_ptr

std::string temp_path(const std::string& name) {
  return (fs::temp_directory_path() / ("flowslam_test_tools_vocabulary_" + name)).string();
}

/// A node line of the DBoW2 text format with all 32 bytes equal to `byte` (DBoW2's double space before the weight).
std::string node_line(int parent, int leaf, int byte, const char* weight) {
  std::string s = std::to_string(parent);
  s.append(leaf != 0 ? " 1" : " 0");
  const std::string b = std::to_string(byte);
  for (int i = 0; i < 32; ++i) {
    s.push_back(' ');
    s.append(b);
  }
  s.append("  ");
  s.append(weight);
  s.push_back('\n');
  return s;
}

Descriptor filled(std::uint8_t byte) {
  Descriptor d;
  d.bytes.fill(byte);
  return d;
}

}  // namespace

TEST_CASE("the committed vocabulary loads with the documented k, L and word count", "[tools][vocabulary]") {
  REQUIRE_COMMITTED_VOCABULARY(voc);
  CHECK(voc.branching() == kModelK);
  CHECK(voc.depth() == kModelL);
  CHECK(voc.weighting() == flowslam::WeightingType::kTfIdf);
  CHECK(voc.scoring() == flowslam::ScoringType::kL1Norm);
  // k^L = 100 000 at most; a well-filled tree has most of them.
  CHECK(voc.size() <= 100000);
  CHECK(voc.size() >= 80000);
  CHECK(voc.node_count() > voc.size());
  std::size_t positive = 0, invalid = 0;
  for (flowslam::WordId w = 0; w < voc.size(); ++w) {
    const double idf = voc.word_weight(w);
    if (!std::isfinite(idf) || idf < 0.0) ++invalid;
    if (idf > 0.0) ++positive;
  }
  CHECK(invalid == 0);
  CHECK(positive == voc.size());  // idf = ln(N / n_w) > 0: no word occurs in every training image
  // The text format round trip is exact.
  const std::string txt = temp_path("committed.txt");
  voc.save_text(txt);
  CHECK(Vocabulary::load_text(txt) == voc);
  fs::remove(txt);
}

TEST_CASE("the committed vocabulary scores views of one scene above unrelated scenes", "[tools][vocabulary]") {
  REQUIRE_COMMITTED_VOCABULARY(voc);
  namespace sim = flowslam::sim;
  // Test seeds: neither the suites' (FNV-1a of the names) nor the trainer's (hash_coords(1, "vocab", s)).
  const std::vector<std::pair<const char*, std::uint64_t>> scenes{
      {"easy_00", 0x7E570001ULL}, {"easy_01", 0x7E570002ULL}, {"easy_02", 0x7E570003ULL}, {"easy_03", 0x7E570004ULL}};
  flowslam::OrbExtractor orb;
  std::vector<BowVector> a, b;
  for (const auto& [name, seed] : scenes) {
    sim::SequenceGenerator gen(sim::sequence_spec(name, seed));
    for (int frame : {40, 43}) {
      BowVector bow;
      FeatureVector fv;
      voc.transform(orb.extract(gen.render(frame).image).descriptors, bow, fv, 3);
      CHECK(bow.size() > 300);
      CHECK(fv.size() > 30);  // depth-2 nodes, as ORB-SLAM3's levelsup 4 on its L = 6
      (frame == 40 ? a : b).push_back(std::move(bow));
    }
  }
  double same_sum = 0.0, other_sum = 0.0;
  int n_other = 0;
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const double same = voc.score(a[i], b[i]);
    same_sum += same;
    for (std::size_t j = 0; j < scenes.size(); ++j) {
      if (j == i) continue;
      const double other = voc.score(a[i], b[j]);
      INFO("scene " << scenes[i].first << ": same " << same << ", vs " << scenes[j].first << " " << other);
      CHECK(same > 2.0 * other);
      other_sum += other;
      ++n_other;
    }
  }
  INFO("mean same-scene score " << same_sum / static_cast<double>(scenes.size()) << ", unrelated "
                                << other_sum / n_other);
  CHECK(same_sum / static_cast<double>(scenes.size()) > 0.05);
}

TEST_CASE("a miniature ORBvoc.txt (header 10 6 0 0) loads via load_text and load_cached", "[tools][vocabulary][io]") {
  // k = 10, L = 6, L1, TF-IDF as ORB-SLAM3's file. Node ids by line: 1 inner (zeros) and 2 leaf (ones) under the
  // root; 3 … 6 a chain of inner nodes under 1 down to depth 5; 7 (zeros) and 8 (0x0F bytes) leaves at depth 6.
  std::string text = "10 6 0 0\n";
  text.append(node_line(0, 0, 0, "0"));
  text.append(node_line(0, 1, 255, "1.5"));
  text.append(node_line(1, 0, 0, "0"));
  text.append(node_line(3, 0, 0, "0"));
  text.append(node_line(4, 0, 0, "0"));
  text.append(node_line(5, 0, 0, "0"));
  text.append(node_line(6, 1, 0, "0.25"));
  text.append(node_line(6, 1, 15, "2"));
  const std::string txt = temp_path("mini.txt");
  const std::string cache = temp_path("mini.bin");
  {
    std::ofstream f(txt, std::ios::binary | std::ios::trunc);
    f << text;
  }
  fs::remove(cache);
  const Vocabulary voc = Vocabulary::load_text(txt);
  CHECK(voc.branching() == 10);
  CHECK(voc.depth() == 6);
  CHECK(voc.node_count() == 9);
  REQUIRE(voc.size() == 3);  // the leaves in node order: 2, 7, 8
  CHECK(voc.word_node(0) == 2);
  CHECK(voc.word_node(1) == 7);
  CHECK(voc.word_node(2) == 8);
  CHECK(voc.word_weight(0) == 1.5);
  CHECK(voc.word_weight(1) == 0.25);
  CHECK(voc.word_weight(2) == 2.0);
  CHECK(voc.node_depth(8) == 6);
  CHECK(voc.transform(filled(0xFF)) == 0);
  CHECK(voc.transform(filled(0x00)) == 1);
  CHECK(voc.transform(filled(0x07)) == 2);  // 96 bits: nearer the zeros at depth 1, nearer 0x0F at depth 6
  // Direct index with ORB-SLAM3's levelsup 4: depth 2 (node 3) for the deep words, the shallow leaf itself for word 0.
  BowVector bow;
  FeatureVector fv;
  voc.transform({filled(0x00), filled(0xFF), filled(0x07), filled(0x01)}, bow, fv, 4);
  CHECK(fv == FeatureVector{{2, {1}}, {3, {0, 2, 3}}});
  // tf-idf: word 1 twice (0x00, 0x01) · 0.25, word 0 · 1.5, word 2 · 2 → total 4.
  REQUIRE(bow.size() == 3);
  CHECK(bow.at(0) == Approx(1.5 / 4.0));
  CHECK(bow.at(1) == Approx(0.5 / 4.0));
  CHECK(bow.at(2) == Approx(2.0 / 4.0));

  // load_cached: writes the cache from the text file, then reads the cache alone.
  CHECK(Vocabulary::load_cached(txt, cache) == voc);
  REQUIRE(fs::exists(cache));
  CHECK(Vocabulary::load_binary(cache) == voc);
  fs::rename(txt, txt + ".moved");
  CHECK(Vocabulary::load_cached(txt, cache) == voc);
  // A corrupt cache is rebuilt from the text file.
  fs::rename(txt + ".moved", txt);
  {
    std::ofstream f(cache, std::ios::binary | std::ios::trunc);
    f << "not a cache";
  }
  CHECK(Vocabulary::load_cached(txt, cache) == voc);
  CHECK(Vocabulary::load_binary(cache) == voc);
  fs::remove(txt);
  fs::remove(cache);
}

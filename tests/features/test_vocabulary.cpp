// SPDX-License-Identifier: BSD-3-Clause
// Tests: the bag-of-words vocabulary (training, tf-idf transform, L1 score, DBoW2 text and binary I/O).
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/features/vocabulary.hpp"

using flowslam::BowVector;
using flowslam::Descriptor;
using flowslam::FeatureVector;
using flowslam::Vocabulary;
using flowslam::VocabularyParams;
using flowslam::WordId;

namespace {

Descriptor random_descriptor(std::mt19937_64& rng) {
  Descriptor d;
  for (auto& b : d.bytes) b = static_cast<std::uint8_t>(rng() & 0xFFU);
  return d;
}

/// Flips each bit with probability p.
Descriptor noisy(const Descriptor& d, double p, std::mt19937_64& rng) {
  std::bernoulli_distribution flip(p);
  Descriptor out = d;
  for (int i = 0; i < flowslam::kDescriptorBits; ++i) {
    if (flip(rng)) out.set_bit(i, !out.bit(i));
  }
  return out;
}

constexpr double kNoise = 0.02;  // ~5 of 256 bits flipped

struct Synthetic {
  std::vector<Descriptor> prototypes;
  std::vector<std::vector<Descriptor>> images;
};

/// 300 prototypes; 120 images of 15 noisy copies of randomly chosen prototypes (few per image, so that words
/// are not in every image and the idf stays informative).
Synthetic make_synthetic(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Synthetic s;
  for (int i = 0; i < 300; ++i) s.prototypes.push_back(random_descriptor(rng));
  for (int i = 0; i < 120; ++i) {
    std::vector<Descriptor> img;
    for (int j = 0; j < 15; ++j) img.push_back(noisy(s.prototypes[rng() % s.prototypes.size()], kNoise, rng));
    s.images.push_back(std::move(img));
  }
  return s;
}

VocabularyParams small_params() {
  VocabularyParams p;
  p.branching = 4;
  p.depth = 3;
  p.seed = 42;
  return p;
}

const Synthetic& synthetic() {
  static const Synthetic s = make_synthetic(7);
  return s;
}

const Vocabulary& trained() {
  static const Vocabulary v = Vocabulary::train(synthetic().images, small_params());
  return v;
}

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("flowslam_test_vocabulary_" + name)).string();
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
}

std::string bytes_line(int value) {
  std::string s;
  for (int i = 0; i < 32; ++i) {
    s.push_back(' ');
    s.append(std::to_string(value));
  }
  return s;
}

}  // namespace

TEST_CASE("training builds a k=4, L=3 tree whose words are stable under bit noise", "[features][vocabulary]") {
  const Vocabulary& voc = trained();
  CHECK(voc.branching() == 4);
  CHECK(voc.depth() == 3);
  INFO("words: " << voc.size() << ", nodes: " << voc.node_count());
  CHECK(voc.size() > 48);
  CHECK(voc.size() <= 64);
  for (WordId w = 0; w < voc.size(); ++w) {
    CHECK(voc.node_depth(voc.word_node(w)) <= 3);
    CHECK(voc.node_depth(voc.word_node(w)) >= 1);
  }
  std::mt19937_64 rng(123);
  int same = 0;
  int total = 0;
  for (const Descriptor& proto : synthetic().prototypes) {
    const WordId w = voc.transform(proto);
    for (int c = 0; c < 10; ++c) {
      same += voc.transform(noisy(proto, kNoise, rng)) == w ? 1 : 0;
      ++total;
    }
  }
  const double fraction = static_cast<double>(same) / total;
  INFO("fraction of noisy copies on their prototype's word: " << fraction);
  CHECK(fraction > 0.9);
}

TEST_CASE("training is deterministic for a seed", "[features][vocabulary]") {
  const Vocabulary again = Vocabulary::train(synthetic().images, small_params());
  CHECK(again == trained());
  VocabularyParams other = small_params();
  other.seed = 43;
  CHECK_FALSE(Vocabulary::train(synthetic().images, other) == trained());
}

TEST_CASE("idf is ln(N / images containing the word)", "[features][vocabulary]") {
  const Vocabulary& voc = trained();
  const auto& images = synthetic().images;
  std::vector<std::set<std::size_t>> seen(voc.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    for (const Descriptor& d : images[i]) seen[voc.transform(d)].insert(i);
  }
  for (WordId w = 0; w < voc.size(); ++w) {
    const double n = std::max<double>(1.0, static_cast<double>(seen[w].size()));
    CHECK(voc.word_weight(w) == Approx(std::log(static_cast<double>(images.size()) / n)).margin(1e-12));
  }
}

TEST_CASE("transform: L1-normalised tf-idf and the direct index at level L - levelsup", "[features][vocabulary]") {
  const Vocabulary& voc = trained();
  const auto& img = synthetic().images[3];
  for (const int levelsup : {0, 1, 2, 3}) {
    BowVector bow;
    FeatureVector fv;
    voc.transform(img, bow, fv, levelsup);
    double sum = 0.0;
    for (const auto& [w, v] : bow) {
      CHECK(v > 0.0);
      sum += v;
    }
    CHECK(sum == Approx(1.0));
    // Expected tf-idf by hand.
    BowVector expected;
    double norm = 0.0;
    for (const Descriptor& d : img) {
      const WordId w = voc.transform(d);
      if (voc.word_weight(w) <= 0.0) continue;
      expected[w] += voc.word_weight(w);
      norm += voc.word_weight(w);
    }
    REQUIRE(expected.size() == bow.size());
    for (const auto& [w, v] : expected) CHECK(bow.at(w) == Approx(v / norm));
    std::size_t listed = 0;
    for (const auto& [node, features] : fv) {
      for (const std::uint32_t i : features) {
        CHECK(voc.parent_node(voc.transform(img[i]), levelsup) == node);
        if (levelsup < 3) CHECK(voc.node_depth(node) <= 3 - levelsup);
        ++listed;
      }
      if (levelsup >= 3) CHECK(node == 0);
    }
    CHECK(listed <= img.size());
    CHECK(listed > 0);
  }
}

TEST_CASE("L1 score: identical images 1, noisy re-observations high, unrelated images low", "[features][vocabulary]") {
  // Hand-computed: s = 1 - 0.5 * (0.5 + 0 + 0.5) = 0.5; scaling does not matter.
  const BowVector a{{1, 0.5}, {2, 0.5}};
  const BowVector b{{2, 0.5}, {3, 0.5}};
  CHECK(flowslam::bow_l1_score(a, b) == Approx(0.5));
  CHECK(flowslam::bow_l1_score(a, BowVector{{1, 4.0}, {2, 4.0}}) == Approx(1.0));
  CHECK(flowslam::bow_l1_score(a, BowVector{}) == 0.0);
  CHECK(flowslam::bow_l1_score(a, BowVector{{7, 1.0}}) == 0.0);

  const Vocabulary& voc = trained();
  const auto& protos = synthetic().prototypes;
  std::mt19937_64 rng(99);
  double unrelated_sum = 0.0;
  double revisit_sum = 0.0;
  int pairs = 0;
  for (int trial = 0; trial < 20; ++trial) {
    // Two images on disjoint prototype sets (12 prototypes each), and a noisy re-observation of the first.
    std::vector<Descriptor> img_a;
    std::vector<Descriptor> img_a2;
    std::vector<Descriptor> img_b;
    for (int j = 0; j < 12; ++j) {
      const Descriptor& pa = protos[static_cast<std::size_t>(trial * 12 + j)];
      const Descriptor& pb = protos[static_cast<std::size_t>((trial * 12 + j + 150) % 300)];
      img_a.push_back(noisy(pa, kNoise, rng));
      img_a2.push_back(noisy(pa, kNoise, rng));
      img_b.push_back(noisy(pb, kNoise, rng));
    }
    const BowVector va = voc.transform(img_a);
    CHECK(voc.score(va, va) == Approx(1.0));
    const double revisit = voc.score(va, voc.transform(img_a2));
    const double unrelated = voc.score(va, voc.transform(img_b));
    CHECK(revisit > unrelated);
    revisit_sum += revisit;
    unrelated_sum += unrelated;
    ++pairs;
  }
  const double unrelated_mean = unrelated_sum / pairs;
  const double revisit_mean = revisit_sum / pairs;
  INFO("unrelated mean " << unrelated_mean << ", re-observation mean " << revisit_mean);
  CHECK(unrelated_mean < 0.3);
  CHECK(revisit_mean > 0.75);
}

TEST_CASE("DBoW2 text format: hand-written file, exact tf-idf", "[features][vocabulary][io]") {
  // k = 2, L = 1: two leaves, all-zero (idf 0.5) and all-ones (idf 2) descriptors; DBoW2's double space included.
  const std::string path = temp_path("hand.txt");
  write_file(path, "2 1  0 0\n0 1" + bytes_line(0) + "  0.5\n0 1" + bytes_line(255) + "  2\n\n");
  const Vocabulary voc = Vocabulary::load_text(path);
  REQUIRE(voc.size() == 2);
  CHECK(voc.node_count() == 3);
  CHECK(voc.word_weight(0) == 0.5);
  CHECK(voc.word_weight(1) == 2.0);
  Descriptor zero;
  Descriptor ones;
  ones.bytes.fill(0xFF);
  Descriptor mostly_ones = ones;
  mostly_ones.bytes[0] = 0;
  BowVector bow;
  FeatureVector fv;
  voc.transform({zero, mostly_ones, zero}, bow, fv, 0);
  // tf-idf: word 0: 2 * 0.5 = 1, word 1: 1 * 2 = 2 → L1-normalised 1/3, 2/3.
  REQUIRE(bow.size() == 2);
  CHECK(bow.at(0) == Approx(1.0 / 3.0));
  CHECK(bow.at(1) == Approx(2.0 / 3.0));
  REQUIRE(fv.size() == 2);
  CHECK(fv.at(1) == std::vector<std::uint32_t>{0, 2});
  CHECK(fv.at(2) == std::vector<std::uint32_t>{1});
  // The same file with Windows line ends loads identically.
  write_file(path, "2 1  0 0\r\n0 1" + bytes_line(0) + "  0.5\r\n0 1" + bytes_line(255) + "  2\r\n");
  CHECK(Vocabulary::load_text(path) == voc);
  std::filesystem::remove(path);
}

TEST_CASE("text and binary round trips are identical", "[features][vocabulary][io]") {
  const Vocabulary& voc = trained();
  const std::string txt = temp_path("rt.txt");
  const std::string bin = temp_path("rt.bin");
  voc.save_text(txt);
  {
    std::ifstream f(txt);
    std::string header;
    std::getline(f, header);
    CHECK(header == "4 3 0 0");
  }
  const Vocabulary from_text = Vocabulary::load_text(txt);
  CHECK(from_text == voc);
  voc.save_binary(bin);
  const Vocabulary from_bin = Vocabulary::load_binary(bin);
  CHECK(from_bin == voc);
  const auto& img = synthetic().images[5];
  CHECK(from_bin.transform(img) == voc.transform(img));

  // load_cached: builds the cache from the text file, then reads the cache.
  const std::string cache = temp_path("cache.bin");
  std::filesystem::remove(cache);
  CHECK(Vocabulary::load_cached(txt, cache) == voc);
  CHECK(std::filesystem::exists(cache));
  std::filesystem::remove(txt);
  CHECK(Vocabulary::load_cached(txt, cache) == voc);
  for (const auto& p : {bin, cache}) std::filesystem::remove(p);
}

TEST_CASE("malformed text files raise errors naming file and line", "[features][vocabulary][io]") {
  const std::string path = temp_path("bad.txt");
  const std::string good_leaf = "0 1" + bytes_line(1) + " 0.5\n";
  const auto expect_error_at = [&](const std::string& text, int line, const std::string& fragment) {
    write_file(path, text);
    INFO(text.substr(0, 60));
    try {
      (void)Vocabulary::load_text(path);
      FAIL("no error raised");
    } catch (const flowslam::ParseError& e) {
      const std::string what = e.what();
      CHECK(e.line() == line);
      CHECK(what.find(path + ":" + std::to_string(line) + ":") == 0);
      CHECK(what.find(fragment) != std::string::npos);
    }
  };
  expect_error_at("", 1, "header");
  expect_error_at("10 x 0 0\n" + good_leaf, 1, "not an integer");
  expect_error_at("10 6 0\n" + good_leaf, 1, "4 integers");
  expect_error_at("1 6 0 0\n" + good_leaf, 1, "branching");
  expect_error_at("10 6 2 0\n" + good_leaf, 1, "not supported");
  expect_error_at("2 1 0 0\n" + good_leaf + "0 1" + bytes_line(2).substr(0, 62) + " 0.5\n", 3, "35 fields");
  expect_error_at("2 1 0 0\n" + good_leaf + "0 1 256" + bytes_line(2).substr(2) + " 0.5\n", 3, "[0, 255]");
  expect_error_at("2 1 0 0\n" + good_leaf + "5 1" + bytes_line(2) + " 0.5\n", 3, "not an earlier node");
  expect_error_at("2 1 0 0\n" + good_leaf + "1 1" + bytes_line(2) + " 0.5\n", 3, "is a leaf");
  expect_error_at("2 1 0 0\n" + good_leaf + "0 2" + bytes_line(2) + " 0.5\n", 3, "is_leaf");
  expect_error_at("2 1 0 0\n" + good_leaf + "0 1" + bytes_line(2) + " abc\n", 3, "weight");
  expect_error_at("2 2 0 0\n" + good_leaf + "0 0" + bytes_line(2) + " 0\n", 3, "without children");
  expect_error_at("2 1 0 0\n" + good_leaf + "0 0" + bytes_line(2) + " 0\n" + "2 1" + bytes_line(2) + " 1\n", 4,
                  "depth");
  expect_error_at("2 1 0 0\n\n", 2, "no nodes");
  std::filesystem::remove(path);
  CHECK_THROWS_AS(Vocabulary::load_text(temp_path("does_not_exist.txt")), flowslam::Error);
  CHECK_THROWS_WITH(Vocabulary::load_text(temp_path("does_not_exist.txt")),
                    Catch::Contains("flowslam_test_vocabulary_does_not_exist.txt"));
}

TEST_CASE("corrupt binary caches are rejected", "[features][vocabulary][io]") {
  const std::string bin = temp_path("corrupt.bin");
  trained().save_binary(bin);
  std::string data;
  {
    std::ifstream f(bin, std::ios::binary);
    data.assign((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  }
  const auto expect_rejected = [&](const std::string& bytes, const std::string& fragment) {
    write_file(bin, bytes);
    CHECK_THROWS_WITH(Vocabulary::load_binary(bin), Catch::Contains(bin) && Catch::Contains(fragment));
  };
  expect_rejected(data.substr(0, 20), "too short");
  expect_rejected(data.substr(0, data.size() - 1), "size");
  std::string bad_magic = data;
  bad_magic[0] = 'X';
  expect_rejected(bad_magic, "magic");
  std::string bad_version = data;
  bad_version[8] = 9;
  expect_rejected(bad_version, "version");
  std::string flipped = data;
  flipped[data.size() / 2] = static_cast<char>(flipped[data.size() / 2] ^ 0x10);
  expect_rejected(flipped, "checksum");
  std::filesystem::remove(bin);
}

TEST_CASE("training rejects bad input", "[features][vocabulary]") {
  CHECK_THROWS_AS(Vocabulary::train({}, small_params()), flowslam::Error);
  CHECK_THROWS_AS(Vocabulary::train({{}, {}}, small_params()), flowslam::Error);
  VocabularyParams p = small_params();
  p.branching = 1;
  CHECK_THROWS_AS(Vocabulary::train(synthetic().images, p), flowslam::Error);
  CHECK_THROWS_AS(Vocabulary().transform(Descriptor{}), flowslam::Error);
  // Fewer descriptors than k: one word each, and each maps to itself.
  std::mt19937_64 rng(5);
  const std::vector<Descriptor> few{random_descriptor(rng), random_descriptor(rng), random_descriptor(rng)};
  const Vocabulary tiny = Vocabulary::train({few}, small_params());
  REQUIRE(tiny.size() == 3);
  for (WordId w = 0; w < 3; ++w) CHECK(tiny.transform(few[w]) == w);
}

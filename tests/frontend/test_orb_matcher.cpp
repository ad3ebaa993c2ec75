// SPDX-License-Identifier: BSD-3-Clause
// Tests: ORB-SLAM3's matching primitives (rotation histogram, best two, SearchForInitialization, SearchByBoW,
// SearchForTriangulation, F12, the epipolar test, scale prediction).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "features/synthetic.hpp"
#include "flowslam/features/feature_grid.hpp"
#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/frontend/orb_matcher.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"

using flowslam::Descriptor;
using flowslam::DescriptorMatch;
using flowslam::Features;
using flowslam::FeatureGrid;
using flowslam::FeatureVector;
using flowslam::ImageBounds;
using flowslam::Keypoint;
using flowslam::Mat3d;
using flowslam::RotationHistogram;
using flowslam::SE3d;
using flowslam::Vec2d;
using flowslam::Vec2f;
using flowslam::Vec3d;
using flowslam::Vocabulary;

namespace {

/// A descriptor with its first n bits set (Hamming distance n to the zero descriptor).
Descriptor with_bits(int n) {
  Descriptor d;
  for (int i = 0; i < n; ++i) d.set_bit(i, true);
  return d;
}

Keypoint keypoint(float x, float y, float angle = 0.0f, int octave = 0) {
  Keypoint k;
  k.pt = Vec2f(x, y);
  k.angle = angle;
  k.octave = octave;
  k.size = 31.0f;
  return k;
}

void add(Features& f, const Keypoint& k, const Descriptor& d) {
  f.keypoints.push_back(k);
  f.descriptors.push_back(d);
}

/// A small vocabulary (k = 10, L = 3) trained on textured images that the tests do not match on.
const Vocabulary& small_vocabulary() {
  static const Vocabulary voc = [] {
    flowslam::OrbExtractor orb;
    std::vector<std::vector<Descriptor>> images;
    for (unsigned seed = 100; seed < 106; ++seed) {
      images.push_back(orb.extract(flowslam::testing::textured_image(640, 480, seed)).descriptors);
    }
    flowslam::VocabularyParams p;
    p.branching = 10;
    p.depth = 3;
    p.seed = 5;
    return Vocabulary::train(images, p);
  }();
  return voc;
}

/// The pixel of the affine map A (2×3, cv::getRotationMatrix2D layout) applied to p.
Vec2d apply(const cv::Mat& A, const Vec2f& p) {
  return Vec2d(A.at<double>(0, 0) * p.x() + A.at<double>(0, 1) * p.y() + A.at<double>(0, 2),
               A.at<double>(1, 0) * p.x() + A.at<double>(1, 1) * p.y() + A.at<double>(1, 2));
}

Mat3d intrinsics(double fx, double fy, double cx, double cy) {
  Mat3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return K;
}

}  // namespace

TEST_CASE("rotation histogram: round(delta/30) bins, 13 of them", "[frontend][matcher][histogram]") {
  CHECK(RotationHistogram::bin_of(0.0f, 0.0f) == 0);
  CHECK(RotationHistogram::bin_of(14.9f, 0.0f) == 0);
  CHECK(RotationHistogram::bin_of(15.0f, 0.0f) == 1);  // 15 · (1/30)f = 0.50000006 → 1
  CHECK(RotationHistogram::bin_of(44.9f, 0.0f) == 1);
  CHECK(RotationHistogram::bin_of(45.1f, 0.0f) == 2);
  CHECK(RotationHistogram::bin_of(100.0f, 10.0f) == 3);  // Δ = 90
  // Negative Δ wraps: −10° → 350° → bin 12, not bin 0: ±10° around zero lands in two bins (the quirk).
  CHECK(RotationHistogram::bin_of(0.0f, 10.0f) == 12);
  CHECK(RotationHistogram::bin_of(10.0f, 0.0f) == 0);
  CHECK(RotationHistogram::bin_of(0.0f, 16.0f) == 11);  // 344° → 11.47
  CHECK(RotationHistogram::bin_of(359.9f, 0.0f) == 12);
  std::set<int> used;
  for (int a = 0; a < 3600; ++a) used.insert(RotationHistogram::bin_of(static_cast<float>(a) * 0.1f, 0.0f));
  CHECK(used.size() == 13);
  CHECK(*used.begin() == 0);
  CHECK(*used.rbegin() == 12);
  // Outside [0, 360) the difference is wrapped instead of asserting.
  CHECK(RotationHistogram::bin_of(725.0f, 0.0f) == 0);
  CHECK(RotationHistogram::bin_of(-400.0f, 0.0f) == 11);  // −400 → 320 → 10.67 → 11
}

TEST_CASE("rotation histogram: three most populated bins and the 10 % rule", "[frontend][matcher][histogram]") {
  const auto fill = [](RotationHistogram& h, float delta, int count, int& next_id) {
    for (int i = 0; i < count; ++i) h.add(delta + 100.0f, 100.0f, next_id++);
  };
  SECTION("the three largest bins kept") {
    RotationHistogram h;
    int id = 0;
    fill(h, 0.0f, 20, id);    // bin 0: ids 0..19
    fill(h, 60.0f, 5, id);    // bin 2: ids 20..24
    fill(h, 90.0f, 3, id);    // bin 3: ids 25..27
    fill(h, 120.0f, 2, id);   // bin 4: ids 28, 29
    fill(h, 180.0f, 1, id);   // bin 6: id 30
    CHECK(h.top_bins() == std::array<int, 3>{0, 2, 3});
    CHECK(h.rejected() == std::vector<int>{28, 29, 30});
  }
  SECTION("2nd below 10 % of the 1st: 2nd and 3rd rejected") {
    RotationHistogram h;
    int id = 0;
    fill(h, 0.0f, 30, id);   // bin 0
    fill(h, 60.0f, 2, id);   // bin 2: 2 < 3
    fill(h, 90.0f, 2, id);   // bin 3
    CHECK(h.top_bins() == std::array<int, 3>{0, -1, -1});
    CHECK(h.rejected() == std::vector<int>{30, 31, 32, 33});
  }
  SECTION("only the 3rd below 10 %") {
    RotationHistogram h;
    int id = 0;
    fill(h, 0.0f, 30, id);   // bin 0
    fill(h, 60.0f, 5, id);   // bin 2
    fill(h, 90.0f, 2, id);   // bin 3: 2 < 3
    CHECK(h.top_bins() == std::array<int, 3>{0, 2, -1});
    CHECK(h.rejected() == std::vector<int>{35, 36});
  }
  SECTION("exactly 10 % is kept; ties go to the lower bin") {
    RotationHistogram h;
    int id = 0;
    fill(h, 0.0f, 30, id);     // bin 0
    fill(h, 300.0f, 3, id);    // bin 10: 3 = 0.1 · 30 is not < 3
    fill(h, 150.0f, 3, id);    // bin 5, same count, lower bin
    fill(h, 240.0f, 3, id);    // bin 8
    CHECK(h.top_bins() == std::array<int, 3>{0, 5, 8});
    CHECK(h.rejected() == std::vector<int>{30, 31, 32});  // bin 10 loses the tie
  }
  SECTION("an empty histogram rejects nothing") {
    RotationHistogram h;
    CHECK(h.top_bins() == std::array<int, 3>{-1, -1, -1});
    CHECK(h.rejected().empty());
  }
}

TEST_CASE("best_two_matches on hand-made descriptors", "[frontend][matcher]") {
  Features f;
  add(f, keypoint(0, 0, 0, 2), with_bits(5));   // 0
  add(f, keypoint(0, 0, 0, 1), with_bits(3));   // 1
  add(f, keypoint(0, 0, 0, 4), with_bits(3));   // 2: ties with 1, stays second
  add(f, keypoint(0, 0, 0, 0), with_bits(10));  // 3
  add(f, keypoint(0, 0, 0, 3), with_bits(1));   // 4: best, but skipped below
  const Descriptor q;
  const std::vector<std::size_t> all{0, 1, 2, 3, 4};

  DescriptorMatch m = flowslam::best_two_matches(q, f, all);
  CHECK(m.index == 4);
  CHECK(m.distance == 1);
  CHECK(m.octave == 3);
  CHECK(m.second_distance == 3);
  CHECK(m.second_octave == 1);

  m = flowslam::best_two_matches(q, f, all, [](std::size_t i) { return i == 4; });
  CHECK(m.index == 1);  // first of the two at distance 3
  CHECK(m.distance == 3);
  CHECK(m.octave == 1);
  CHECK(m.second_distance == 3);
  CHECK(m.second_octave == 4);

  const std::vector<std::size_t> order{3, 0};  // candidates in the given order: 10 then 5
  m = flowslam::best_two_matches(q, f, order);
  CHECK(m.index == 0);
  CHECK(m.distance == 5);
  CHECK(m.second_distance == 10);
  CHECK(m.second_octave == 0);

  const std::vector<std::size_t> one{3};
  m = flowslam::best_two_matches(q, f, one);
  CHECK(m.index == 3);
  CHECK(m.second_distance == 256);
  CHECK(m.second_octave == -1);

  m = flowslam::best_two_matches(q, f, std::vector<std::size_t>{});
  CHECK(m.index == -1);
  CHECK(m.distance == 256);
}

TEST_CASE("search_for_initialization: one-to-one, better later match wins, octave 0, ratio", "[frontend][matcher][init]") {
  const ImageBounds bounds = ImageBounds::from_size(640, 480);
  SECTION("a better later match replaces an earlier one") {
    Features f1, f2;
    add(f1, keypoint(100, 100), with_bits(20));  // distance 20 to f2[0]
    add(f1, keypoint(110, 100), with_bits(10));  // distance 10: takes f2[0]
    add(f2, keypoint(105, 100), Descriptor{});
    const FeatureGrid g2(bounds, f2.keypoints);
    std::vector<Vec2f> prev;
    std::vector<int> m12;
    CHECK(flowslam::search_for_initialization(f1, f2, g2, prev, m12) == 1);
    CHECK(m12 == std::vector<int>{-1, 0});
    REQUIRE(prev.size() == 2);
    CHECK(prev[0] == Vec2f(100, 100));  // initialised from f1, unmatched: unchanged
    CHECK(prev[1] == Vec2f(105, 100));  // moved to the matched f2 position
  }
  SECTION("a worse later match does not") {
    Features f1, f2;
    add(f1, keypoint(100, 100), with_bits(10));
    add(f1, keypoint(110, 100), with_bits(20));
    add(f2, keypoint(105, 100), Descriptor{});
    const FeatureGrid g2(bounds, f2.keypoints);
    std::vector<Vec2f> prev;
    std::vector<int> m12;
    CHECK(flowslam::search_for_initialization(f1, f2, g2, prev, m12) == 1);
    CHECK(m12 == std::vector<int>{0, -1});
  }
  SECTION("TH_LOW, the ratio, the window and octave 0") {
    Features f1, f2;
    add(f1, keypoint(100, 100), with_bits(51));              // 0: > TH_LOW
    add(f1, keypoint(300, 300), with_bits(30));              // 1: 30 vs 32: 30 < 0.9·32 = 28.8 fails
    add(f1, keypoint(500, 100, 0, 1), with_bits(0));         // 2: octave 1 is not searched
    add(f1, keypoint(500, 400), with_bits(0));               // 3: f2[4] is 100 px away: outside the strict window
    add(f2, keypoint(100, 100), Descriptor{});               // 0
    add(f2, keypoint(300, 300), Descriptor{});               // 1: distance 30 to f1[1]
    Descriptor d32 = with_bits(30);
    d32.set_bit(200, true);
    d32.set_bit(201, true);
    add(f2, keypoint(305, 300), d32);                        // 2: distance 2 to f1[1]
    add(f2, keypoint(500, 100, 0, 1), Descriptor{});         // 3
    add(f2, keypoint(600, 400), Descriptor{});               // 4
    // f1[1] = bits 0..29; f2[1] = zero → 30; f2[2] = bits 0..29 + 200, 201 → 2. Best 2, second 30: accepted.
    const FeatureGrid g2(bounds, f2.keypoints);
    std::vector<Vec2f> prev;
    std::vector<int> m12;
    CHECK(flowslam::search_for_initialization(f1, f2, g2, prev, m12) == 1);
    CHECK(m12 == std::vector<int>{-1, 2, -1, -1});
    // Make the two candidates of f1[1] nearly equal: 30 vs 32 fails the 0.9 ratio.
    f2.descriptors[2] = with_bits(62);  // distance 32 to f1[1]
    prev.clear();
    CHECK(flowslam::search_for_initialization(f1, f2, g2, prev, m12) == 0);
    CHECK(flowslam::search_for_initialization(f1, f2, g2, prev, m12, 100.0f, 0.95f) == 1);  // 30 < 30.4
    // A window of 101 px reaches f2[4] from f1[3].
    prev.clear();
    CHECK(flowslam::search_for_initialization(f1, f2, g2, prev, m12, 101.0f) == 1);
    CHECK(m12[3] == 4);
  }
}

TEST_CASE("search_for_initialization on an image and its shifted copy", "[frontend][matcher][init]") {
  const cv::Mat img1 = flowslam::testing::textured_image(640, 480, 11);
  const double dx = 17.0, dy = -11.0;
  const cv::Mat A = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy);
  cv::Mat img2;
  cv::warpAffine(img1, img2, A, img1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  flowslam::OrbExtractor orb(flowslam::OrbExtractorConfig{2000, 1.2, 8, 20, 7});
  const Features f1 = orb.extract(img1);
  const Features f2 = orb.extract(img2);
  const FeatureGrid g2(ImageBounds::from_size(640, 480), f2.keypoints);
  std::vector<Vec2f> prev;
  std::vector<int> m12;
  const int n = flowslam::search_for_initialization(f1, f2, g2, prev, m12);
  int counted = 0, correct = 0;
  std::set<int> used2;
  for (std::size_t i1 = 0; i1 < m12.size(); ++i1) {
    if (m12[i1] < 0) continue;
    ++counted;
    const auto i2 = static_cast<std::size_t>(m12[i1]);
    CHECK(f1.keypoints[i1].octave == 0);
    CHECK(f2.keypoints[i2].octave == 0);
    CHECK(used2.insert(m12[i1]).second);  // one-to-one
    CHECK(prev[i1] == f2.keypoints[i2].pt);
    const Vec2f expected = f1.keypoints[i1].pt + Vec2f(static_cast<float>(dx), static_cast<float>(dy));
    if ((f2.keypoints[i2].pt - expected).norm() < 1.5f) ++correct;
  }
  CHECK(counted == n);
  INFO("matches " << n << ", correct " << correct);
  CHECK(n >= 150);
  CHECK(correct >= 0.9 * n);
  // A second call starts from the updated prev_matched (the shift already absorbed) and keeps the matches.
  const int n_again = flowslam::search_for_initialization(f1, f2, g2, prev, m12, 20.0f);
  CHECK(n_again >= 0.9 * n);
}

TEST_CASE("search_by_bow: same node only, usable masks, ratio, first i2 wins", "[frontend][matcher][bow]") {
  Features f1, f2;
  add(f1, keypoint(0, 0), with_bits(0));    // 0
  add(f1, keypoint(0, 0), with_bits(1));    // 1: also nearest to f2[0], but f2[0] is taken by f1[0]
  add(f1, keypoint(0, 0), with_bits(40));   // 2: only in node 9 of fv1 (absent from fv2)
  add(f1, keypoint(0, 0), with_bits(100));  // 3: unusable
  add(f2, keypoint(0, 0), with_bits(0));    // 0
  add(f2, keypoint(0, 0), with_bits(30));   // 1
  add(f2, keypoint(0, 0), with_bits(40));   // 2
  add(f2, keypoint(0, 0), with_bits(100));  // 3
  const FeatureVector fv1{{4, {0, 1, 3}}, {9, {2}}};
  const FeatureVector fv2{{2, {2}}, {4, {0, 1, 3}}};
  const std::vector<char> usable1{1, 1, 1, 0};
  const std::vector<char> all2{1, 1, 1, 1};
  // f1[0] → f2[0] (0 vs 30); f1[1] → f2[1]? distances: f2[1] 29, f2[3] 99 → 29 < 0.9 · 99: accepted.
  auto m = flowslam::search_by_bow(fv1, f1, usable1, fv2, f2, all2, 0.9f, false);
  CHECK(m == std::vector<std::pair<int, int>>{{0, 0}, {1, 1}});
  // Without f2[1] usable, f1[1]'s best left is f2[3] at 99 > TH_LOW.
  const std::vector<char> no1{1, 0, 1, 1};
  m = flowslam::search_by_bow(fv1, f1, usable1, fv2, f2, no1, 0.9f, false);
  CHECK(m == std::vector<std::pair<int, int>>{{0, 0}});
  // A stricter ratio: f1[1]: 29 < 0.25 · 99 = 24.75 fails.
  m = flowslam::search_by_bow(fv1, f1, usable1, fv2, f2, all2, 0.25f, false);
  CHECK(m == std::vector<std::pair<int, int>>{{0, 0}});
  // f1[3] (unusable) would match f2[3] exactly if usable.
  m = flowslam::search_by_bow(fv1, f1, std::vector<char>{1, 1, 1, 1}, fv2, f2, all2, 0.9f, false);
  CHECK(m == std::vector<std::pair<int, int>>{{0, 0}, {1, 1}, {3, 3}});
  // max_distance raises TH_LOW.
  m = flowslam::search_by_bow(fv1, f1, usable1, fv2, f2, no1, 0.9f, false, 100);
  CHECK(m == std::vector<std::pair<int, int>>{{0, 0}, {1, 3}});
  CHECK_THROWS_AS(flowslam::search_by_bow(fv1, f1, std::vector<char>{1}, fv2, f2, all2, 0.9f, false),
                  flowslam::Error);
}

TEST_CASE("search_by_bow on an image and a rotated, shifted copy", "[frontend][matcher][bow]") {
  const Vocabulary& voc = small_vocabulary();
  const cv::Mat img1 = flowslam::testing::textured_image(640, 480, 21);
  cv::Mat A = cv::getRotationMatrix2D(cv::Point2f(320.0f, 240.0f), 30.0, 1.0);
  A.at<double>(0, 2) += 12.0;
  A.at<double>(1, 2) += -8.0;
  cv::Mat img2;
  cv::warpAffine(img1, img2, A, img1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  flowslam::OrbExtractor orb;
  const Features f1 = orb.extract(img1);
  const Features f2 = orb.extract(img2);
  flowslam::BowVector b1, b2;
  FeatureVector fv1, fv2;
  voc.transform(f1.descriptors, b1, fv1, 1);  // nodes at depth 2, as ORB-SLAM3's levelsup 4 of L = 6
  voc.transform(f2.descriptors, b2, fv2, 1);
  CHECK(fv1.size() > 20);
  const std::vector<char> all1(f1.size(), 1), all2(f2.size(), 1);
  const auto count_correct = [&](const std::vector<std::pair<int, int>>& m) {
    int correct = 0;
    for (const auto& [i1, i2] : m) {
      const Vec2d expected = apply(A, f1.keypoints[static_cast<std::size_t>(i1)].pt);
      const Vec2f& got = f2.keypoints[static_cast<std::size_t>(i2)].pt;
      const double tol = 2.0 * std::pow(1.2, f2.keypoints[static_cast<std::size_t>(i2)].octave);
      if ((got.cast<double>() - expected).norm() < tol) ++correct;
    }
    return correct;
  };
  const auto with = flowslam::search_by_bow(fv1, f1, all1, fv2, f2, all2, 0.75f, true);
  const auto without = flowslam::search_by_bow(fv1, f1, all1, fv2, f2, all2, 0.75f, false);
  const int ok_with = count_correct(with), ok_without = count_correct(without);
  INFO("with orientation check " << with.size() << " (" << ok_with << " correct), without " << without.size() << " ("
                                 << ok_without << " correct)");
  CHECK(with.size() >= 100);
  CHECK(ok_with >= 0.9 * static_cast<double>(with.size()));
  // The check only removes matches (the matching before it is the same), and those it removes are mostly wrong.
  const std::set<std::pair<int, int>> without_set(without.begin(), without.end());
  for (const auto& p : with) CHECK(without_set.count(p) == 1);
  const int removed = static_cast<int>(without.size() - with.size());
  const int removed_correct = ok_without - ok_with;
  if (removed >= 5) CHECK(removed_correct < removed / 2);
  std::set<int> used2;
  for (std::size_t k = 0; k < with.size(); ++k) {
    CHECK(used2.insert(with[k].second).second);
    if (k > 0) CHECK(with[k - 1].first < with[k].first);
    {  // same vocabulary node on both sides
      flowslam::WordId w1 = 0, w2 = 0;
      double wt = 0.0;
      flowslam::NodeId n1 = 0, n2 = 0;
      voc.transform(f1.descriptors[static_cast<std::size_t>(with[k].first)], w1, wt, n1, 1);
      voc.transform(f2.descriptors[static_cast<std::size_t>(with[k].second)], w2, wt, n2, 1);
      CHECK(n1 == n2);
    }
  }
  // The 30° rotation puts the bulk of the matches at Δ = angle1 − angle2 = ±30°: the middle of bin 1 or 11 (a 20°
  // rotation would put the −20° = 340° of the correct matches astride the 345° edge of bins 11 and 12, and the
  // check would drop the smaller part: ORB-SLAM3's quirk).
  std::array<int, RotationHistogram::kLength> counts{};
  for (const auto& [i1, i2] : with) {
    ++counts[static_cast<std::size_t>(RotationHistogram::bin_of(f1.keypoints[static_cast<std::size_t>(i1)].angle,
                                                                f2.keypoints[static_cast<std::size_t>(i2)].angle))];
  }
  const auto mode = std::max_element(counts.begin(), counts.end()) - counts.begin();
  CHECK((mode == 1 || mode == 11));
  CHECK(counts[static_cast<std::size_t>(mode)] >= 0.8 * static_cast<double>(with.size()));
}

TEST_CASE("fundamental_from_poses: x1' F12 x2 = 0 for projected points", "[frontend][matcher][epipolar]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Mat3d K1 = intrinsics(500, 510, 320, 240);
  const Mat3d K2 = intrinsics(420, 415, 300, 250);
  for (int trial = 0; trial < 10; ++trial) {
    const SE3d T_c1_w = SE3d::exp((flowslam::Vec6d() << u(rng), u(rng), u(rng), 0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng)).finished());
    const SE3d T_c2_w = SE3d::exp((flowslam::Vec6d() << u(rng), u(rng), u(rng), 0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng)).finished());
    const Mat3d F12 = flowslam::fundamental_from_poses(T_c1_w, T_c2_w, K1, K2);
    REQUIRE(F12.norm() > 0.0);
    const Mat3d Fn = F12 / F12.norm();
    int tested = 0;
    for (int k = 0; k < 50; ++k) {
      // A point in front of camera 1, then in front of both.
      const Vec3d p_c1(2.0 * u(rng), 2.0 * u(rng), 4.0 + 2.0 * u(rng));
      const Vec3d p_w = T_c1_w.inverse() * p_c1;
      const Vec3d p_c2 = T_c2_w * p_w;
      if (p_c2.z() < 0.5) continue;
      const Vec3d x1 = K1 * (p_c1 / p_c1.z());
      const Vec3d x2 = K2 * (p_c2 / p_c2.z());
      CHECK(std::abs(x1.dot(Fn * x2)) < 1e-9 * x1.norm() * x2.norm());
      // The squared pixel distance to the epipolar line is ~0, so the test passes at octave 0.
      CHECK(flowslam::epipolar_distance_ok(x1.head<2>(), x2.head<2>(), F12, 1.0));
      // A point off the epipolar line fails: move x2 along the line's normal by 3 px (9 > 3.84).
      const Vec3d l2 = F12.transpose() * x1;
      const Vec2d n = l2.head<2>().normalized();
      CHECK_FALSE(flowslam::epipolar_distance_ok(x1.head<2>(), x2.head<2>() + 3.0 * n, F12, 1.0));
      ++tested;
    }
    CHECK(tested > 10);
  }
}

TEST_CASE("epipolar_distance_ok: 3.84 sigma^2 threshold, degenerate lines fail", "[frontend][matcher][epipolar]") {
  // Pure x translation, identity rotation and K: epipolar lines are horizontal rows y = y1.
  const Mat3d K = Mat3d::Identity();
  const SE3d T_c1_w;
  const SE3d T_c2_w(Mat3d::Identity(), Vec3d(-1.0, 0.0, 0.0));
  const Mat3d F12 = flowslam::fundamental_from_poses(T_c1_w, T_c2_w, K, K);
  const Vec2d x1(0.2, 0.5);
  // Distance to the line is |y2 − y1| (F12 scaled to a unit normal here: F = [t]x).
  CHECK(flowslam::epipolar_distance_ok(x1, Vec2d(3.0, 0.5 + 1.95), F12, 1.0));   // 3.80 < 3.84
  CHECK_FALSE(flowslam::epipolar_distance_ok(x1, Vec2d(3.0, 0.5 + 1.97), F12, 1.0));  // 3.88
  CHECK(flowslam::epipolar_distance_ok(x1, Vec2d(-2.0, 0.5 - 2.3), F12, 1.44));  // 5.29 < 5.53 (octave 1)
  CHECK_FALSE(flowslam::epipolar_distance_ok(x1, Vec2d(-2.0, 0.5 - 2.4), F12, 1.44));  // 5.76
  CHECK_FALSE(flowslam::epipolar_distance_ok(x1, x1, Mat3d::Zero(), 1.0));
}

TEST_CASE("search_for_triangulation on a rendered two-view scene with the epipolar test", "[frontend][matcher][triangulation]") {
  namespace sim = flowslam::sim;
  sim::SequenceSpec spec = sim::sequence_spec("easy_01", 0xF1A7F00DULL);  // a test seed, not the suite's
  sim::SequenceGenerator gen(spec);
  const sim::SimFrame v1 = gen.render(10);
  const sim::SimFrame v2 = gen.render(14);
  const auto& cam = spec.camera;
  const Mat3d K = intrinsics(cam.fx, cam.fy, cam.cx, cam.cy);
  const SE3d T_c1_w = v1.T_world_cam.inverse();
  const SE3d T_c2_w = v2.T_world_cam.inverse();
  REQUIRE((T_c1_w.inverse().translation() - T_c2_w.inverse().translation()).norm() > 0.4);  // ~0.5 m baseline

  flowslam::OrbExtractor orb;
  const Features f1 = orb.extract(v1.image);
  const Features f2 = orb.extract(v2.image);
  const Vocabulary& voc = small_vocabulary();
  flowslam::BowVector b1, b2;
  FeatureVector fv1, fv2;
  voc.transform(f1.descriptors, b1, fv1, 1);
  voc.transform(f2.descriptors, b2, fv2, 1);

  const Mat3d F12 = flowslam::fundamental_from_poses(T_c1_w, T_c2_w, K, K);
  // ORB-SLAM3 CreateNewMapPoints' tests: not within sqrt(100·s(octave2)) px of the epipole, on the epipolar line.
  const Vec3d C1_c2 = T_c2_w * T_c1_w.inverse().translation();
  const Vec2d epipole = (K * (C1_c2 / C1_c2.z())).head<2>();
  std::vector<double> s(8), sigma2(8);
  for (int l = 0; l < 8; ++l) {
    s[static_cast<std::size_t>(l)] = orb.scale_factor(l);
    sigma2[static_cast<std::size_t>(l)] = orb.sigma2(l);
  }
  int accept_calls = 0;
  const auto accept = [&](int i1, int i2) {
    ++accept_calls;
    const Keypoint& k1 = f1.keypoints[static_cast<std::size_t>(i1)];
    const Keypoint& k2 = f2.keypoints[static_cast<std::size_t>(i2)];
    const Vec2d x2 = k2.pt.cast<double>();
    if ((epipole - x2).squaredNorm() < 100.0 * s[static_cast<std::size_t>(k2.octave)]) return false;
    return flowslam::epipolar_distance_ok(k1.pt.cast<double>(), x2, F12, sigma2[static_cast<std::size_t>(k2.octave)]);
  };
  // Half of view 1's keypoints "have a map point" already.
  std::vector<char> usable1(f1.size()), usable2(f2.size(), 1);
  for (std::size_t i = 0; i < f1.size(); ++i) usable1[i] = static_cast<char>(i % 2);
  const auto m = flowslam::search_for_triangulation(fv1, f1, usable1, fv2, f2, usable2, accept);
  CHECK(accept_calls > 0);

  // Ground truth from view 1's depth: back-project, move to view 2, project.
  int correct = 0;
  std::set<int> used2;
  for (std::size_t k = 0; k < m.size(); ++k) {
    const auto [i1, i2] = m[k];
    CHECK(usable1[static_cast<std::size_t>(i1)] == 1);
    CHECK(used2.insert(i2).second);
    if (k > 0) CHECK(m[k - 1].first < i1);
    CHECK(hamming_distance(f1.descriptors[static_cast<std::size_t>(i1)], f2.descriptors[static_cast<std::size_t>(i2)]) <=
          flowslam::kHammingThLow);
    const Keypoint& k1 = f1.keypoints[static_cast<std::size_t>(i1)];
    const Keypoint& k2 = f2.keypoints[static_cast<std::size_t>(i2)];
    const Vec2d x2 = k2.pt.cast<double>();
    CHECK(flowslam::epipolar_distance_ok(k1.pt.cast<double>(), x2, F12, sigma2[static_cast<std::size_t>(k2.octave)]));
    const int u = static_cast<int>(std::lround(k1.pt.x())), v = static_cast<int>(std::lround(k1.pt.y()));
    const float z = v1.depth.at<float>(v, u);
    if (!(z > 0.0f)) continue;
    const Vec3d p_c1 = cam.unproject(k1.pt.x(), k1.pt.y(), z);
    const Vec3d p_c2 = T_c2_w * (T_c1_w.inverse() * p_c1);
    if (p_c2.z() <= 0.0) continue;
    const Vec2d expected = cam.project(p_c2);
    if ((expected - x2).norm() < 3.0 * s[static_cast<std::size_t>(k2.octave)]) ++correct;
  }
  INFO("triangulation matches " << m.size() << ", correct by depth " << correct);
  CHECK(m.size() >= 40);
  CHECK(correct >= 0.85 * static_cast<double>(m.size()));

  // Without the epipolar test many more, mostly wrong, pairs pass: the accept callback is what filters.
  const auto loose = flowslam::search_for_triangulation(fv1, f1, usable1, fv2, f2, usable2,
                                                        [](int, int) { return true; });
  CHECK(loose.size() > m.size());
}

TEST_CASE("predict_octave: ceil(log(dmax/d)/log 1.2) clamped to [0, 7]", "[frontend][matcher][scale]") {
  const double dmax = 10.0;
  CHECK(flowslam::predict_octave(dmax, dmax, 8, 1.2) == 0);                     // ratio 1: ceil(0)
  CHECK(flowslam::predict_octave(12.0, dmax, 8, 1.2) == 0);                     // farther than dmax: clamped
  CHECK(flowslam::predict_octave(dmax / std::pow(1.2, 0.5), dmax, 8, 1.2) == 1);
  CHECK(flowslam::predict_octave(dmax / std::pow(1.2, 2.5), dmax, 8, 1.2) == 3);
  CHECK(flowslam::predict_octave(dmax / std::pow(1.2, 6.1), dmax, 8, 1.2) == 7);
  CHECK(flowslam::predict_octave(dmax / std::pow(1.2, 9.0), dmax, 8, 1.2) == 7);  // clamped
  CHECK(flowslam::predict_octave(0.0, dmax, 8, 1.2) == 7);
  CHECK(flowslam::predict_octave(1.0, 0.0, 8, 1.2) == 0);
  CHECK(flowslam::predict_octave(dmax / std::pow(2.0, 1.5), dmax, 4, 2.0) == 2);
  CHECK(flowslam::predict_octave(0.5, dmax, 1, 1.2) == 0);  // one level
  // Monotonic: nearer → finer detail seen from farther → higher octave.
  int prev = 0;
  for (double d = dmax; d > 0.5; d *= 0.97) {
    const int o = flowslam::predict_octave(d, dmax, 8, 1.2);
    CHECK(o >= prev);
    prev = o;
  }
  CHECK(prev == 7);
}

// SPDX-License-Identifier: BSD-3-Clause
// Tests: the ORB extractor (budgets, pyramid, orientation, distribution, descriptors, determinism, bad input).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <set>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/io/settings.hpp"
#include "support/data.hpp"
#include "synthetic.hpp"

using flowslam::Features;
using flowslam::OrbExtractor;

namespace {

/// Number of cells of a gx×gy grid over the image that hold at least one keypoint.
int occupancy(const std::vector<cv::Point2f>& pts, cv::Size img, int gx, int gy) {
  std::set<int> cells;
  for (const auto& p : pts) {
    const int cx = std::clamp(static_cast<int>(p.x * static_cast<float>(gx) / static_cast<float>(img.width)), 0, gx - 1);
    const int cy = std::clamp(static_cast<int>(p.y * static_cast<float>(gy) / static_cast<float>(img.height)), 0, gy - 1);
    cells.insert(cy * gx + cx);
  }
  return static_cast<int>(cells.size());
}

std::vector<cv::Point2f> points_of(const Features& f) {
  std::vector<cv::Point2f> out;
  for (const auto& kp : f.keypoints) out.emplace_back(kp.pt.x(), kp.pt.y());
  return out;
}

std::vector<cv::Point2f> points_of(const std::vector<cv::KeyPoint>& kps) {
  std::vector<cv::Point2f> out;
  for (const auto& kp : kps) out.push_back(kp.pt);
  return out;
}

bool identical(const Features& a, const Features& b) {
  return a.keypoints == b.keypoints && a.descriptors == b.descriptors;
}

}  // namespace

TEST_CASE("per-level budgets are ORB-SLAM3's geometric series and sum to n_features", "[features][orb]") {
  CHECK(OrbExtractor::level_budgets(1000, 1.2, 8) == std::vector<int>{217, 181, 151, 126, 105, 87, 73, 60});
  CHECK(OrbExtractor::level_budgets(5000, 1.2, 8) == std::vector<int>{1086, 905, 754, 628, 524, 436, 364, 303});
  CHECK(OrbExtractor::level_budgets(1000, 1.2, 1) == std::vector<int>{1000});
  // (For budgets of a few features the rounded first levels can already exceed N; ORB-SLAM3 then gives the
  // last level 0, and so does level_budgets. Realistic budgets sum exactly.)
  for (const int n : {100, 999, 1000, 2000, 5000}) {
    for (const int levels : {1, 2, 4, 8, 12}) {
      for (const double s : {1.1, 1.2, 1.5, 2.0}) {
        const auto b = OrbExtractor::level_budgets(n, s, levels);
        INFO("n " << n << " levels " << levels << " scale " << s);
        REQUIRE(static_cast<int>(b.size()) == levels);
        CHECK(std::accumulate(b.begin(), b.end(), 0) == n);
        CHECK(std::all_of(b.begin(), b.end(), [](int v) { return v >= 0; }));
      }
    }
  }
  const OrbExtractor orb;
  CHECK(orb.features_per_level() == std::vector<int>{217, 181, 151, 126, 105, 87, 73, 60});
}

TEST_CASE("scale factors and sigma² per level are ORB-SLAM3's", "[features][orb]") {
  const OrbExtractor orb;
  REQUIRE(orb.n_levels() == 8);
  for (int l = 0; l < 8; ++l) {
    CHECK(orb.scale_factor(l) == Approx(std::pow(1.2, l)).epsilon(1e-12));
    CHECK(orb.inv_scale_factor(l) == Approx(1.0 / std::pow(1.2, l)).epsilon(1e-12));
    CHECK(orb.sigma2(l) == Approx(std::pow(1.44, l)).epsilon(1e-12));
    CHECK(orb.inv_sigma2(l) * orb.sigma2(l) == Approx(1.0).epsilon(1e-14));
  }
  CHECK(orb.scale_factors().size() == 8);
  CHECK(orb.level_sigma2().size() == 8);
  CHECK(orb.inv_level_sigma2().size() == 8);
  CHECK(orb.inv_scale_factors().size() == 8);
  CHECK(orb.scale_factor(0) == 1.0);
  CHECK(orb.scale_factor(7) == Approx(3.5831808));  // 1.2^7
  CHECK(orb.sigma2(7) == Approx(12.8391846));      // 1.44^7
}

TEST_CASE("Config matches io's OrbExtractorSettings and validates", "[features][orb]") {
  flowslam::OrbExtractorSettings s;
  CHECK(OrbExtractor::Config::from(s) == OrbExtractor::Config{});
  s.n_features = 2000;
  s.min_th_fast = 5;
  const auto c = OrbExtractor::Config::from(s);
  CHECK(c.n_features == 2000);
  CHECK(c.min_th_fast == 5);
  const auto flow = OrbExtractor::Config::original_resolution_only();
  CHECK(flow.n_levels == 1);
  CHECK(flow.n_features == 1000);
  OrbExtractor::Config bad;
  bad.scale_factor = 1.0;
  CHECK_THROWS_AS(OrbExtractor(bad), flowslam::Error);
  bad = {};
  bad.n_levels = 0;
  CHECK_THROWS_AS(OrbExtractor(bad), flowslam::Error);
  bad = {};
  bad.min_th_fast = 30;
  CHECK_THROWS_AS(OrbExtractor(bad), flowslam::Error);
}

TEST_CASE("the pyramid has ORB-SLAM3's level sizes, border and resampling", "[features][orb][pyramid]") {
  const cv::Mat img = flowslam::testing::textured_image(640, 480, 1);
  flowslam::ImagePyramid pyr;
  pyr.build(img, 8, 1.2);
  REQUIRE(pyr.n_levels() == 8);
  const std::vector<cv::Size> want = {{640, 480}, {533, 400}, {444, 333}, {370, 278},
                                      {309, 231}, {257, 193}, {214, 161}, {179, 134}};
  constexpr int b = flowslam::ImagePyramid::kEdgeThreshold;
  for (int l = 0; l < 8; ++l) {
    INFO("level " << l);
    CHECK(pyr.level(l).size() == want[static_cast<std::size_t>(l)]);
    CHECK(pyr.padded(l).size() == want[static_cast<std::size_t>(l)] + cv::Size(2 * b, 2 * b));
    // Reflect-101 border: padded column b−k mirrors level column k (k = 1..19), likewise rows.
    const cv::Mat& p = pyr.padded(l);
    const cv::Mat& lev = pyr.level(l);
    bool border_ok = true;
    for (int k = 1; k <= b; ++k) {
      border_ok = border_ok && p.at<std::uint8_t>(b + 5, b - k) == lev.at<std::uint8_t>(5, k);
      border_ok = border_ok && p.at<std::uint8_t>(b - k, b + 7) == lev.at<std::uint8_t>(k, 7);
      border_ok = border_ok && p.at<std::uint8_t>(b + 3, b + lev.cols - 1 + k) == lev.at<std::uint8_t>(3, lev.cols - 1 - k);
    }
    CHECK(border_ok);
    if (l > 0) {
      // Each level is resized from the previous one, not from level 0.
      cv::Mat expect;
      cv::resize(pyr.level(l - 1), expect, lev.size(), 0, 0, cv::INTER_LINEAR);
      CHECK(cv::norm(expect, lev, cv::NORM_INF) == 0.0);
    }
  }
  CHECK(cv::norm(pyr.level(0), img, cv::NORM_INF) == 0.0);
  // Deep copies.
  flowslam::ImagePyramid copy = pyr;
  CHECK(copy.level(3).data != pyr.level(3).data);
  CHECK(cv::norm(copy.level(3), pyr.level(3), cv::NORM_INF) == 0.0);
}

TEST_CASE("the orientation disc is a symmetric radius-15 disc", "[features][orb][orientation]") {
  const auto& e = flowslam::detail::disc_row_extents();
  REQUIRE(e.size() == 16);
  CHECK(e[0] == 15);
  int asymmetric = 0, outside_circle = 0, inner_missing = 0, area = 0;
  for (int v = 0; v <= 15; ++v) {
    if (v > 0) CHECK(e[static_cast<std::size_t>(v)] <= e[static_cast<std::size_t>(v - 1)]);
    for (int u = 0; u <= 15; ++u) {
      const bool in = u <= e[static_cast<std::size_t>(v)];
      const bool in_transposed = v <= e[static_cast<std::size_t>(u)];
      asymmetric += in != in_transposed ? 1 : 0;  // symmetric under x <-> y
      const int r2 = u * u + v * v;
      outside_circle += in && r2 > 15.5 * 15.5 ? 1 : 0;  // no pixel beyond the circle's half-pixel rim
      inner_missing += !in && r2 <= 14 * 14 ? 1 : 0;     // every pixel well inside is taken
      area += in ? 1 : 0;
    }
  }
  CHECK(asymmetric == 0);
  CHECK(outside_circle == 0);
  CHECK(inner_missing == 0);
  // One quadrant with its two half-axes: about π·15.5²/4 + 15.5 ≈ 204 pixels.
  CHECK(area >= 195);
  CHECK(area <= 212);
}

TEST_CASE("intensity-centroid angle points up an intensity ramp", "[features][orb][orientation]") {
  // I(u, v) = 128 + 6·(u cos θ + v sin θ): the centroid lies along θ (image axes, y down).
  for (const double theta_deg : {0.0, 17.0, 30.0, 90.0, 135.0, 200.0, 271.0, 330.0}) {
    const double th = theta_deg * CV_PI / 180.0;
    cv::Mat img(41, 41, CV_8UC1);
    for (int y = 0; y < 41; ++y) {
      for (int x = 0; x < 41; ++x) {
        const double val = 128.0 + 6.0 * ((x - 20) * std::cos(th) + (y - 20) * std::sin(th));
        img.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(val);
      }
    }
    const float a = flowslam::detail::intensity_centroid_angle(img, 20, 20);
    double err = std::fmod(std::abs(a - theta_deg), 360.0);
    err = std::min(err, 360.0 - err);
    INFO("theta " << theta_deg << " got " << a);
    CHECK(err < 0.6);  // rounding of the ramp to grey levels + fastAtan2's 0.3°
    CHECK(a >= 0.0f);
    CHECK(a < 360.0f);
  }
}

TEST_CASE("extract: counts, bounds and fields on a textured image", "[features][orb]") {
  const cv::Mat img = flowslam::testing::textured_image(640, 480, 2);
  OrbExtractor orb;
  const Features f = orb.extract(img);
  const auto budget = orb.features_per_level();
  REQUIRE(f.descriptors.size() == f.keypoints.size());
  CHECK(f.size() >= 990);
  CHECK(f.size() <= 1000 + 3 * 8);
  std::vector<int> per_level(8, 0);
  int out_of_bounds = 0, bad_fields = 0, unsorted = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    const auto& kp = f.keypoints[i];
    REQUIRE(kp.octave >= 0);
    REQUIRE(kp.octave < 8);
    ++per_level[static_cast<std::size_t>(kp.octave)];
    const double s = orb.scale_factor(kp.octave);
    // Level pixels in [19, cols_l − 19): FAST's 3-px ring inside the 16-px detection margin.
    const cv::Size lev = orb.pyramid().level(kp.octave).size();
    const double xl = kp.pt.x() / s, yl = kp.pt.y() / s;
    out_of_bounds += (xl < 19.0 - 1e-3 || yl < 19.0 - 1e-3 || xl > lev.width - 20 + 1e-3 || yl > lev.height - 20 + 1e-3) ? 1 : 0;
    bad_fields += (kp.size != Approx(31.0 * s).epsilon(1e-6) || kp.angle < 0.0f || kp.angle >= 360.0f ||
                   kp.response <= 0.0f || std::abs(xl - std::round(xl)) > 1e-3)
                      ? 1
                      : 0;
    if (i > 0) unsorted += kp.octave < f.keypoints[i - 1].octave ? 1 : 0;
  }
  CHECK(out_of_bounds == 0);
  CHECK(bad_fields == 0);
  CHECK(unsorted == 0);
  for (std::size_t l = 0; l < 8; ++l) {
    INFO("level " << l << ": " << per_level[l] << " of " << budget[l]);
    CHECK(per_level[l] >= budget[l] * 9 / 10);
    CHECK(per_level[l] <= budget[l] + 3);
  }
}

TEST_CASE("extract is deterministic", "[features][orb]") {
  const cv::Mat img = flowslam::testing::textured_image(640, 480, 3);
  OrbExtractor a, b;
  const Features fa = a.extract(img);
  const Features fa2 = a.extract(img.clone());
  const Features fb = b.extract(img);
  CHECK(identical(fa, fa2));
  CHECK(identical(fa, fb));
  // A different image in between does not leak state.
  (void)a.extract(flowslam::testing::textured_image(752, 480, 4));
  CHECK(identical(a.extract(img), fa));
  OrbExtractor c = a;  // copies get their own buffers
  CHECK(identical(c.extract(img), fa));
  // The parallel stages give the same output on one thread.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const Features single = OrbExtractor().extract(img);
  cv::setNumThreads(threads);
  CHECK(identical(single, fa));
}

TEST_CASE("descriptors are rBRIEF on our own level images, with cv::ORB's octave semantics", "[features][orb][descriptor]") {
  const cv::Mat img = flowslam::testing::textured_image(640, 480, 5);
  OrbExtractor orb;
  const Features f = orb.extract(img);
  auto cv_orb = cv::ORB::create(1000, 1.2f, 8, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);

  // (1) Each level's descriptors are those of its keypoints (level coordinates, octave 0) on a stand-alone
  // copy of our level image: the ROI views and their borders change nothing.
  int compared = 0, different = 0;
  for (int l = 0; l < 8; ++l) {
    std::vector<cv::KeyPoint> at_level;
    std::vector<std::size_t> idx;
    const float s = flowslam::pyramid_level_scale(1.2, l);
    for (std::size_t i = 0; i < f.size(); ++i) {
      const auto& kp = f.keypoints[i];
      if (kp.octave != l) continue;
      at_level.emplace_back(cv::Point2f(kp.pt.x() / s, kp.pt.y() / s), 31.0f, kp.angle, kp.response, 0);
      idx.push_back(i);
    }
    cv::Mat desc;
    cv_orb->compute(orb.pyramid().level(l).clone(), at_level, desc);
    REQUIRE(static_cast<std::size_t>(desc.rows) == idx.size());
    for (std::size_t k = 0; k < idx.size(); ++k) {
      ++compared;
      different += flowslam::descriptor_from_row(desc, static_cast<int>(k)) == f.descriptors[idx[k]] ? 0 : 1;
    }
  }
  CHECK(compared == static_cast<int>(f.size()));
  CHECK(different == 0);

  // (2) cv::ORB describing the full image with our level-0 positions and octaves (its own pyramid) agrees:
  // exactly at level 0, and within a few bits above it, where its pyramid resamples with INTER_LINEAR_EXACT
  // instead of ORB-SLAM3's INTER_LINEAR. The wrong octave (one level off) gives unrelated descriptors: the
  // comparison is sharp enough to catch a scale mistake.
  std::vector<cv::KeyPoint> full = flowslam::to_cv_keypoints(f.keypoints);
  std::vector<cv::KeyPoint> off = full;
  for (auto& kp : off) kp.octave = kp.octave < 7 ? kp.octave + 1 : kp.octave - 1;
  cv::Mat d_full, d_off;
  cv_orb->compute(img, full, d_full);
  cv_orb->compute(img, off, d_off);
  REQUIRE(static_cast<std::size_t>(d_full.rows) == f.size());  // sorted by level: cv::ORB keeps our order
  std::vector<double> dist_sum(8, 0.0), dist_off(8, 0.0);
  std::vector<int> n(8, 0);
  for (std::size_t i = 0; i < f.size(); ++i) {
    const auto o = static_cast<std::size_t>(f.keypoints[i].octave);
    dist_sum[o] += flowslam::hamming_distance(flowslam::descriptor_from_row(d_full, static_cast<int>(i)), f.descriptors[i]);
    ++n[o];
  }
  // The off-by-one-octave set is re-sorted by cv::ORB; compare it by position instead.
  double off_total = 0.0;
  int off_n = 0;
  for (int r = 0; r < d_off.rows; ++r) {
    for (std::size_t i = 0; i < f.size(); ++i) {
      if (f.keypoints[i].pt.x() != off[static_cast<std::size_t>(r)].pt.x ||
          f.keypoints[i].pt.y() != off[static_cast<std::size_t>(r)].pt.y) continue;
      off_total += flowslam::hamming_distance(flowslam::descriptor_from_row(d_off, r), f.descriptors[i]);
      ++off_n;
      break;
    }
  }
  CHECK(dist_sum[0] == 0.0);
  for (std::size_t l = 1; l < 8; ++l) {
    INFO("level " << l << ": mean Hamming distance to cv::ORB's own pyramid " << dist_sum[l] / n[l]);
    CHECK(dist_sum[l] / n[l] < 3.0);  // measured 0.4–1.3
  }
  REQUIRE(off_n > 900);
  INFO("one octave off: mean Hamming distance " << off_total / off_n);
  CHECK(off_total / off_n > 25.0);  // measured 40
}

TEST_CASE("orientation equals cv::ORB's at cv::ORB's own keypoints", "[features][orb][orientation]") {
  // The same disc and moments: the angle of a cv::ORB keypoint, recomputed by intensity_centroid_angle on the
  // same pixels (cv::ORB's level images: INTER_LINEAR_EXACT from the previous level), is bit-identical.
  const cv::Mat img = flowslam::testing::textured_image(640, 480, 10);
  std::vector<cv::Mat> levels = {img};
  for (int l = 1; l < 8; ++l) {
    const float s = static_cast<float>(std::pow(1.2, l));  // cv::ORB's getScale
    cv::Mat next;
    cv::resize(levels.back(), next, cv::Size(cvRound(640 / s), cvRound(480 / s)), 0, 0, cv::INTER_LINEAR_EXACT);
    levels.push_back(next);
  }
  std::vector<cv::KeyPoint> kps;
  cv::ORB::create(1000, 1.2f, 8, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20)->detect(img, kps);
  REQUIRE(kps.size() >= 900);
  int different = 0;
  std::set<int> octaves;
  for (const auto& kp : kps) {
    const float s = static_cast<float>(std::pow(1.2, kp.octave));
    const float a = flowslam::detail::intensity_centroid_angle(levels[static_cast<std::size_t>(kp.octave)],
                                                               cvRound(kp.pt.x / s), cvRound(kp.pt.y / s));
    different += a == kp.angle ? 0 : 1;
    octaves.insert(kp.octave);
  }
  CHECK(octaves.size() == 8);
  CHECK(different == 0);
}

TEST_CASE("quadtree spreads keypoints more evenly than cv::ORB and strongest-N FAST", "[features][orb]") {
  // The right half has a quarter of the contrast: the strongest corners all sit on the left.
  const cv::Mat img = flowslam::testing::textured_image(640, 480, 6, 0.25);
  // 8 levels against cv::ORB with the same pyramid and budget (FAST 20, Harris, strongest N per level).
  OrbExtractor orb;
  const Features f = orb.extract(img);
  auto cv_orb = cv::ORB::create(1000, 1.2f, 8, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);
  std::vector<cv::KeyPoint> cv_kps;
  cv_orb->detect(img, cv_kps);
  // The original resolution only against the strongest N FAST corners (threshold 7) of the whole image.
  OrbExtractor orb1(OrbExtractor::Config::original_resolution_only());
  const Features f1 = orb1.extract(img);
  std::vector<cv::KeyPoint> fast;
  cv::FAST(img, fast, 7, true);
  cv::KeyPointsFilter::retainBest(fast, static_cast<int>(f1.size()));
  const int occ_ours = occupancy(points_of(f), img.size(), 16, 12);
  const int occ_cv = occupancy(points_of(cv_kps), img.size(), 16, 12);
  const int occ_ours1 = occupancy(points_of(f1), img.size(), 16, 12);
  const int occ_fast = occupancy(points_of(fast), img.size(), 16, 12);
  INFO("occupied cells of 16x12: 8 levels: ours " << occ_ours << " (" << f.size() << " keypoints), cv::ORB " << occ_cv
                                                  << " (" << cv_kps.size() << "); 1 level: ours " << occ_ours1 << " ("
                                                  << f1.size() << "), strongest-N FAST " << occ_fast << " ("
                                                  << fast.size() << ")");
  CHECK(occ_ours >= 160);  // of 192; the outer ring is thinner (19·s(l) px margins)
  CHECK(occ_ours >= occ_cv + 60);
  CHECK(occ_ours1 >= 175);
  CHECK(occ_ours1 >= occ_fast + 40);
}

TEST_CASE("original-resolution-only extraction (the flow variants)", "[features][orb]") {
  const cv::Mat img = flowslam::testing::textured_image(640, 480, 7);
  OrbExtractor orb(OrbExtractor::Config::original_resolution_only());
  REQUIRE(orb.n_levels() == 1);
  CHECK(orb.features_per_level() == std::vector<int>{1000});
  const Features f = orb.extract(img);
  CHECK(f.size() >= 990);
  CHECK(f.size() <= 1003);
  CHECK(f.descriptors.size() == f.size());
  CHECK(std::all_of(f.keypoints.begin(), f.keypoints.end(), [](const auto& kp) { return kp.octave == 0 && kp.size == 31.0f; }));
  CHECK(occupancy(points_of(f), img.size(), 16, 12) >= 185);
  // Same level-0 candidates and rule as the 8-level extractor's level 0, with a larger budget: a superset
  // of most of the level-0 positions.
  OrbExtractor full;
  const Features g = full.extract(img);
  std::set<std::pair<int, int>> pos;
  for (const auto& kp : f.keypoints) pos.insert({static_cast<int>(kp.pt.x()), static_cast<int>(kp.pt.y())});
  int level0 = 0, shared = 0;
  for (const auto& kp : g.keypoints) {
    if (kp.octave != 0) continue;
    ++level0;
    shared += pos.count({static_cast<int>(kp.pt.x()), static_cast<int>(kp.pt.y())}) > 0 ? 1 : 0;
  }
  INFO(shared << " of " << level0 << " level-0 keypoints shared");
  CHECK(shared >= level0 / 2);
}

TEST_CASE("bad and degenerate input", "[features][orb]") {
  OrbExtractor orb;
  CHECK_THROWS_AS(orb.extract(cv::Mat()), flowslam::Error);
  CHECK_THROWS_AS(orb.extract(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0))), flowslam::Error);
  CHECK_THROWS_AS(orb.extract(cv::Mat(480, 640, CV_32FC1, cv::Scalar::all(0))), flowslam::Error);
  // A black frame: no corners, no descriptors, no crash.
  const Features black = orb.extract(cv::Mat(480, 640, CV_8UC1, cv::Scalar::all(0)));
  CHECK(black.empty());
  CHECK(black.descriptors.empty());
  // Tiny images: the levels that are too small to hold a corner are skipped.
  for (const cv::Size sz : {cv::Size(1, 1), cv::Size(30, 30), cv::Size(45, 40), cv::Size(80, 60)}) {
    const cv::Mat tiny = flowslam::testing::textured_image(std::max(sz.width, 16), std::max(sz.height, 16), 8)(
        cv::Rect(0, 0, sz.width, sz.height));
    const Features t = orb.extract(tiny);
    CHECK(t.descriptors.size() == t.keypoints.size());
  }
  // A ROI of a bigger image works like a copy of it.
  const cv::Mat big = flowslam::testing::textured_image(800, 600, 9);
  const cv::Mat roi = big(cv::Rect(100, 70, 640, 480));
  CHECK(identical(orb.extract(roi), orb.extract(roi.clone())));
}

TEST_CASE("extract on a real TartanAir frame", "[features][orb][real]") {
  FLOWSLAM_REQUIRE_DATA(dir, "tartanair_hospital_P000_189");
  const cv::Mat img = cv::imread((dir / "image_left" / "000000_left.png").string(), cv::IMREAD_GRAYSCALE);
  REQUIRE_FALSE(img.empty());
  OrbExtractor orb;
  const Features f = orb.extract(img);
  INFO("keypoints " << f.size());
  // Frame 0 is a low-texture view: some levels have fewer candidates than their budget.
  CHECK(f.size() >= 700);
  CHECK(f.size() <= 1024);
  CHECK(identical(orb.extract(img), f));
}

TEST_CASE("the vectorised intensity-centroid moments equal the scalar sums", "[features][orb][orientation]") {
  const cv::Mat img = flowslam::testing::textured_image(200, 150, 11);
  cv::Mat noise(150, 200, CV_8UC1);
  cv::RNG rng(12);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);  // the full grey range: the int16 sums must not overflow
  cv::Mat white(150, 200, CV_8UC1, cv::Scalar::all(255));
  int checked = 0, wrong = 0;
  for (const cv::Mat* m : std::vector<const cv::Mat*>{&img, &noise, &white}) {
    const auto step = static_cast<std::ptrdiff_t>(m->step1());
    for (int y = 15; y < m->rows - 15; y += 3) {
      for (int x = 15; x + 16 < m->cols; x += 2) {
        int a01 = 0, a10 = 0, b01 = 0, b10 = 0;
        const std::uint8_t* c = m->ptr<std::uint8_t>(y) + x;
        flowslam::detail::intensity_centroid_moments(c, step, a01, a10);
        flowslam::detail::intensity_centroid_moments_scalar(c, step, b01, b10);
        ++checked;
        wrong += a01 == b01 && a10 == b10 ? 0 : 1;
      }
    }
  }
  CHECK(checked > 5000);
  CHECK(wrong == 0);
  // Near the right edge (no 16th column) the scalar sums are used: same angle as one column further in.
  const float a = flowslam::detail::intensity_centroid_angle(img, img.cols - 16, 40);
  int m01 = 0, m10 = 0;
  flowslam::detail::intensity_centroid_moments_scalar(img.ptr<std::uint8_t>(40) + img.cols - 16,
                                                      static_cast<std::ptrdiff_t>(img.step1()), m01, m10);
  CHECK(a == cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10)));
}

TEST_CASE("the rBRIEF pattern recovered from cv::ORB describes as cv::ORB::compute does", "[features][orb][descriptor]") {
  const auto& pattern = flowslam::detail::orb_pattern();
  REQUIRE(pattern.valid);
  CHECK(pattern.radius > 15.0f);  // the learned pattern reaches into the patch's corners (31-px square)
  CHECK(pattern.radius < 19.0f);
  // Random keypoints down to the 19-px margin, random and axis angles, on a view into a larger image (the blur
  // reads the real pixels around it, as cv::ORB's does) and on a smooth real-like image.
  cv::RNG rng(99);
  cv::Mat big(520, 700, CV_8UC1);
  rng.fill(big, cv::RNG::UNIFORM, 0, 256);
  const std::vector<cv::Mat> imgs = {big(cv::Rect(30, 20, 640, 480)), flowslam::testing::textured_image(640, 480, 13)};
  auto cv_orb = cv::ORB::create(500, 1.2f, 1, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);
  int compared = 0, different = 0;
  for (const cv::Mat& img : imgs) {
    std::vector<cv::KeyPoint> kps;
    for (int n = 0; n < 2000; ++n) {
      const float angle = n < 16 ? 22.5f * static_cast<float>(n) : rng.uniform(0.0f, 360.0f);
      const int x = n % 7 == 0 ? 19 : (n % 7 == 1 ? img.cols - 20 : rng.uniform(19, img.cols - 19));
      const int y = n % 5 == 0 ? 19 : (n % 5 == 1 ? img.rows - 20 : rng.uniform(19, img.rows - 19));
      kps.emplace_back(cv::Point2f(static_cast<float>(x), static_cast<float>(y)), 31.0f, angle, 0.0f, 0);
    }
    std::vector<cv::KeyPoint> kept = kps;
    cv::Mat ref, blurred;
    cv_orb->compute(img, kept, ref);
    REQUIRE(ref.rows == static_cast<int>(kps.size()));
    flowslam::detail::orb_blur(img, cv::Rect(0, 0, img.cols, img.rows), blurred);
    for (std::size_t i = 0; i < kps.size(); ++i) {
      flowslam::Descriptor d;
      const int x = cvRound(kps[i].pt.x), y = cvRound(kps[i].pt.y);
      flowslam::detail::rbrief_describe(blurred.ptr<std::uint8_t>(y) + x, static_cast<std::ptrdiff_t>(blurred.step1()),
                                        kps[i].angle, pattern, d.bytes.data());
      ++compared;
      different += d == flowslam::descriptor_from_row(ref, static_cast<int>(i)) ? 0 : 1;
    }
  }
  CHECK(compared == 4000);
  CHECK(different == 0);
}

TEST_CASE("the descriptor blur of a sub-box equals that of the whole level", "[features][orb][descriptor]") {
  // extract blurs only the bounding box of a level's keypoints (widened by the pattern's reach): GaussianBlur's
  // value at a pixel must not depend on the box it is computed in.
  flowslam::ImagePyramid pyr;
  pyr.build(flowslam::testing::textured_image(640, 480, 14), 3, 1.2);
  cv::RNG rng(15);
  long differing = 0, pixels = 0;
  for (int l = 0; l < pyr.n_levels(); ++l) {
    const cv::Mat& lev = pyr.level(l);
    cv::Mat full, part;
    flowslam::detail::orb_blur(lev, cv::Rect(0, 0, lev.cols, lev.rows), full);
    for (int k = 0; k < 30; ++k) {
      const int x = rng.uniform(0, lev.cols - 1), y = rng.uniform(0, lev.rows - 1);
      const cv::Rect box(x, y, rng.uniform(1, lev.cols - x + 1), rng.uniform(1, lev.rows - y + 1));
      flowslam::detail::orb_blur(lev, box, part);
      differing += cv::countNonZero(part != full(box));
      pixels += box.area();
    }
  }
  CHECK(pixels > 500000);
  CHECK(differing == 0);
}

TEST_CASE("extract describes through cv::ORB::compute bit-identically when the pattern is unavailable", "[features][orb][descriptor]") {
  // The fallback path (an OpenCV whose pattern could not be recovered) and the own rBRIEF give the same output.
  const flowslam::detail::OrbPattern unavailable;  // valid == false
  REQUIRE_FALSE(unavailable.valid);
  OrbExtractor fast, fallback(OrbExtractor::Config{}, unavailable);
  for (const cv::Mat& img : {flowslam::testing::textured_image(640, 480, 16), flowslam::testing::textured_image(752, 480, 17, 0.3)}) {
    const Features a = fast.extract(img), b = fallback.extract(img);
    CHECK(a.size() > 900);
    CHECK(identical(a, b));
  }
  const OrbExtractor copy = fallback;  // copies keep the pattern
  CHECK(identical(OrbExtractor(copy).extract(flowslam::testing::textured_image(640, 480, 16)),
                  fast.extract(flowslam::testing::textured_image(640, 480, 16))));
}

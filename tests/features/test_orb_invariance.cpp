// SPDX-License-Identifier: BSD-3-Clause
// Tests: orientation and descriptor invariance of the ORB extractor under a known rotation and scaling.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/features/orb_extractor.hpp"
#include "synthetic.hpp"

using flowslam::Features;
using flowslam::OrbExtractor;

namespace {

/// A 640×480 view of a large textured image and the same view after warping the large image by `M`
/// (rotation/scaling about the view's centre), with the map from view-A pixels to view-B pixels.
struct WarpedPair {
  cv::Mat a, b;
  cv::Matx23d M_b_a;  ///< view B pixel = M_b_a · [view A pixel; 1]
};

WarpedPair warped_pair(double angle_deg, double scale, unsigned seed) {
  const cv::Mat big = flowslam::testing::textured_image(1000, 1000, seed);
  const cv::Point2f centre(500.0f, 500.0f);
  const cv::Mat M = cv::getRotationMatrix2D(centre, angle_deg, scale);
  cv::Mat warped;
  cv::warpAffine(big, warped, M, big.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  const cv::Rect view(180, 260, 640, 480);  // centred on (500, 500)
  WarpedPair p;
  p.a = big(view).clone();
  p.b = warped(view).clone();
  const cv::Matx23d Mb(M);
  // b_view = M (a_view + o) − o
  const cv::Vec2d o(view.x, view.y);
  p.M_b_a = Mb;
  for (int r = 0; r < 2; ++r) p.M_b_a(r, 2) = Mb(r, 0) * o[0] + Mb(r, 1) * o[1] + Mb(r, 2) - o[r];
  return p;
}

cv::Point2d apply(const cv::Matx23d& M, const flowslam::Vec2f& p) {
  return {M(0, 0) * p.x() + M(0, 1) * p.y() + M(0, 2), M(1, 0) * p.x() + M(1, 1) * p.y() + M(1, 2)};
}

double angle_error_deg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return std::min(d, 360.0 - d);
}

/// Angle of direction `deg` after the linear part of M (image axes).
double mapped_angle(const cv::Matx23d& M, double deg) {
  const double t = deg * CV_PI / 180.0;
  const double dx = M(0, 0) * std::cos(t) + M(0, 1) * std::sin(t);
  const double dy = M(1, 0) * std::cos(t) + M(1, 1) * std::sin(t);
  double out = std::atan2(dy, dx) * 180.0 / CV_PI;
  return out < 0.0 ? out + 360.0 : out;
}

struct MatchStats {
  int matches = 0, inliers = 0;
  [[nodiscard]] double ratio() const { return matches > 0 ? static_cast<double>(inliers) / matches : 0.0; }
};

/// Mutual nearest neighbours by Hamming distance, with distance <= th and the nearest-neighbour ratio test
/// best < 0.8·second (ORB-SLAM3's local-map ratio, spec §3); an inlier when the B keypoint lies within
/// 3·s(octave_B) px of A's position mapped by the known warp.
MatchStats match_and_score(const Features& fa, const Features& fb, const cv::Matx23d& M, const OrbExtractor& orb,
                           int th) {
  struct Nn {
    std::size_t arg = 0;
    int best = std::numeric_limits<int>::max(), second = std::numeric_limits<int>::max();
  };
  auto nearest = [](const flowslam::Descriptor& d, const std::vector<flowslam::Descriptor>& set) {
    Nn nn;
    for (std::size_t j = 0; j < set.size(); ++j) {
      const int dist = flowslam::hamming_distance(d, set[j]);
      if (dist < nn.best) {
        nn.second = nn.best;
        nn.best = dist;
        nn.arg = j;
      } else if (dist < nn.second) {
        nn.second = dist;
      }
    }
    return nn;
  };
  MatchStats st;
  for (std::size_t i = 0; i < fa.size(); ++i) {
    const Nn nn = nearest(fa.descriptors[i], fb.descriptors);
    if (nn.best > th || static_cast<double>(nn.best) >= 0.8 * nn.second) continue;
    if (nearest(fb.descriptors[nn.arg], fa.descriptors).arg != i) continue;
    ++st.matches;
    const cv::Point2d q = apply(M, fa.keypoints[i].pt);
    const auto& kb = fb.keypoints[nn.arg];
    const double err = std::hypot(kb.pt.x() - q.x, kb.pt.y() - q.y);
    st.inliers += err < 3.0 * orb.scale_factor(kb.octave) ? 1 : 0;
  }
  return st;
}

}  // namespace

TEST_CASE("orientation follows a 30° rotation of the image", "[features][orb][orientation]") {
  const WarpedPair p = warped_pair(30.0, 1.0, 21);
  OrbExtractor orb;
  const Features fa = orb.extract(p.a);
  const Features fb = orb.extract(p.b);
  // Pair the keypoints that are re-detected at the same octave within 1.5·s px of the warped position.
  std::vector<double> err;
  for (const auto& ka : fa.keypoints) {
    const cv::Point2d q = apply(p.M_b_a, ka.pt);
    double best = 1.5 * orb.scale_factor(ka.octave);
    const flowslam::Keypoint* match = nullptr;
    for (const auto& kb : fb.keypoints) {
      if (kb.octave != ka.octave) continue;
      const double d = std::hypot(kb.pt.x() - q.x, kb.pt.y() - q.y);
      if (d < best) best = d, match = &kb;
    }
    if (match != nullptr) err.push_back(angle_error_deg(match->angle, mapped_angle(p.M_b_a, ka.angle)));
  }
  REQUIRE(err.size() >= 150);
  std::sort(err.begin(), err.end());
  const double median = err[err.size() / 2];
  const double within5 =
      static_cast<double>(std::count_if(err.begin(), err.end(), [](double e) { return e < 5.0; })) / err.size();
  INFO(err.size() << " re-detected keypoints: median angle error " << median << "°, " << 100.0 * within5
                  << " % within 5°");
  // The expected shift is −30° in image axes (getRotationMatrix2D turns the picture counter-clockwise as
  // displayed, i.e. clockwise in y-down axes); mapped_angle applies it from M itself.
  CHECK(mapped_angle(p.M_b_a, 0.0) == Approx(330.0).margin(1e-9));
  CHECK(median < 3.0);
  CHECK(within5 > 0.7);
}

TEST_CASE("descriptors match across a 30° rotation and a 1.2× scaling", "[features][orb][descriptor]") {
  OrbExtractor orb;
  SECTION("rotation 30°") {
    const WarpedPair p = warped_pair(30.0, 1.0, 22);
    const MatchStats st = match_and_score(orb.extract(p.a), orb.extract(p.b), p.M_b_a, orb, 64);
    INFO(st.matches << " mutual matches, " << st.inliers << " inliers");
    CHECK(st.matches >= 250);
    CHECK(st.ratio() >= 0.9);
  }
  SECTION("scale 1.2") {
    const WarpedPair p = warped_pair(0.0, 1.2, 23);
    const MatchStats st = match_and_score(orb.extract(p.a), orb.extract(p.b), p.M_b_a, orb, 64);
    INFO(st.matches << " mutual matches, " << st.inliers << " inliers");
    CHECK(st.matches >= 250);
    CHECK(st.ratio() >= 0.9);
  }
  SECTION("control: a different image gives almost no consistent matches") {
    const WarpedPair p = warped_pair(0.0, 1.0, 24);
    const WarpedPair q = warped_pair(0.0, 1.0, 25);
    const MatchStats st = match_and_score(orb.extract(p.a), orb.extract(q.a), p.M_b_a, orb, 64);
    INFO(st.matches << " mutual matches, " << st.inliers << " inliers");
    CHECK(st.ratio() < 0.1);
  }
}

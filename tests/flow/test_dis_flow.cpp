// SPDX-License-Identifier: BSD-3-Clause
// DisFlow (OpenCV DIS, PRESET_MEDIUM) on a synthetic textured image shifted by a known sub-pixel amount.
#include <algorithm>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/flow/dis_flow.hpp"

using namespace flowslam;

namespace {
cv::Mat textured(int w, int h) {
  cv::Mat noise(h, w, CV_32F);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::Mat smooth;
  cv::GaussianBlur(noise, smooth, cv::Size(0, 0), 2.0);
  cv::normalize(smooth, smooth, 20, 235, cv::NORM_MINMAX);
  cv::Mat out;
  smooth.convertTo(out, CV_8U);
  return out;
}
double median(std::vector<float> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}
}  // namespace

TEST_CASE("DisFlow recovers a synthetic shift", "[flow][dis]") {
  const cv::Mat im1 = textured(320, 240);
  const double tx = 3.4;
  const double ty = -2.1;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, tx, 0, 1, ty);  // dst(p + t) = src(p): flow = t
  cv::Mat im2;
  cv::warpAffine(im1, im2, m, im1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);

  for (const bool fb : {false, true}) {
    DisFlow dis(DisFlowOptions{.forward_backward_confidence = fb});
    const auto a = dis.prepare(GrayImageView(im1.data, im1.cols, im1.rows, static_cast<std::ptrdiff_t>(im1.step)));
    const auto b = dis.prepare(im2);
    const FlowField f = dis.estimate(a, b);
    REQUIRE(f.width == 320);
    REQUIRE(f.height == 240);
    CHECK(f.iterations == 0);
    std::vector<float> fx, fy, cx;
    for (int y = 20; y < 220; ++y)
      for (int x = 20; x < 300; ++x) {
        const Vec2f v = f.flow_at(x, y);
        fx.push_back(v.x());
        fy.push_back(v.y());
        cx.push_back(f.confidence_at(Vec2f(static_cast<float>(x), static_cast<float>(y))).x());
      }
    CHECK(median(fx) == Approx(tx).margin(0.1));
    CHECK(median(fy) == Approx(ty).margin(0.1));
    if (!fb) {
      CHECK(*std::min_element(f.confidence.begin(), f.confidence.end()) == 1.0f);
    } else {
      CHECK(median(cx) > 0.8);  // forward and backward agree on a clean shift
    }
  }
  // Self-pair: zero flow.
  DisFlow dis;
  const auto a = dis.prepare(im1);
  const FlowField z = dis.estimate(a, a);
  double worst = 0.0;
  for (const float v : z.flow) worst = std::max(worst, static_cast<double>(std::abs(v)));
  CHECK(worst < 0.05);
  // Size mismatch is an error.
  const cv::Mat small = textured(160, 120);
  CHECK_THROWS_AS(dis.estimate(a, dis.prepare(small)), Error);
}

TEST_CASE("DisFlow: a pair's flow does not depend on the pairs estimated before it", "[flow][dis]") {
  // cv::DISOpticalFlow::calc starts from the flow buffer it is handed when that has the frame's size; DisFlow must not
  // hand it the previous pair's flow. A flat patch, where DIS has nothing to go on, keeps whatever it starts from.
  cv::Mat im1 = textured(320, 240);
  im1(cv::Rect(80, 60, 160, 120)).setTo(128);
  const cv::Mat shift_near = (cv::Mat_<double>(2, 3) << 1, 0, 1.5, 0, 1, 0.5);
  const cv::Mat shift_far = (cv::Mat_<double>(2, 3) << 1, 0, -12.0, 0, 1, 9.0);
  cv::Mat near, far;
  cv::warpAffine(im1, near, shift_near, im1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  cv::warpAffine(im1, far, shift_far, im1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  for (const bool fb : {false, true}) {
    DisFlow fresh(DisFlowOptions{.forward_backward_confidence = fb});
    const FlowField want = fresh.estimate(fresh.prepare(im1), fresh.prepare(near));
    DisFlow used(DisFlowOptions{.forward_backward_confidence = fb});
    (void)used.estimate(used.prepare(im1), used.prepare(far));
    const FlowField got = used.estimate(used.prepare(im1), used.prepare(near));
    CHECK(got.flow == want.flow);
    CHECK(got.confidence == want.confidence);
  }
}

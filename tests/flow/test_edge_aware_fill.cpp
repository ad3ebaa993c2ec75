// SPDX-License-Identifier: BSD-3-Clause
// EdgeAwareFill: the estimator's kept pixels untouched, a corrupted region repaired by the interpolation of the rest.
#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include <Eigen/LU>
#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/flow/edge_aware_fill.hpp"

using namespace flowslam;

namespace {

constexpr int kW = 160, kH = 120;

/// A stand-in estimator whose flow is known: f(p) = A·p + t from frame 0 to frame 1 and its exact inverse back,
/// except that the forward flow is 0 with confidence 0 inside `hole` (a surface it could not see moving).
struct AffineStandIn {
  struct FrameFeatures {
    int index = 0;
  };
  Eigen::Matrix2f A = Eigen::Matrix2f::Identity();
  Vec2f t = Vec2f::Zero();
  cv::Rect hole;
  int prepared = 0;

  [[nodiscard]] Vec2f truth(const Vec2f& p) const { return (A - Eigen::Matrix2f::Identity()) * p + t; }

  FrameFeatures prepare(const GrayImageView&) { return {prepared++}; }
  FlowField estimate(const FrameFeatures& a, const FrameFeatures& b) {
    FlowField f;
    estimate(a, b, f);
    return f;
  }
  void estimate(const FrameFeatures& a, const FrameFeatures& b, FlowField& out) {
    out.resize(kW, kH);
    const std::size_t n = out.plane();
    const Eigen::Matrix2f A_inv = A.inverse();
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * kW + static_cast<std::size_t>(x);
        const Vec2f p(static_cast<float>(x), static_cast<float>(y));
        Vec2f f = a.index < b.index ? truth(p) : Vec2f(A_inv * (p - t) - p);  // backward: p = A·q + t
        float c = 1.0f;
        if (a.index < b.index && hole.contains(cv::Point(x, y))) {
          f.setZero();
          c = 0.0f;
        }
        out.flow[i] = f.x();
        out.flow[n + i] = f.y();
        out.confidence[i] = out.confidence[n + i] = c;
      }
  }
};
static_assert(FlowEstimator<AffineStandIn>);

cv::Mat textured() {
  cv::Mat noise(kH, kW, CV_32F);
  cv::RNG rng(11);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.5);
  cv::normalize(noise, noise, 20, 235, cv::NORM_MINMAX);
  cv::Mat out;
  noise.convertTo(out, CV_8U);
  return out;
}

GrayImageView view(const cv::Mat& m) { return {m.data, m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step)}; }

/// Median and maximum end-point error against the stand-in's true flow over the pixels of `region`.
std::pair<double, double> errors(const FlowField& f, const AffineStandIn& net, const cv::Rect& region) {
  std::vector<double> e;
  for (int y = region.y; y < region.y + region.height; ++y)
    for (int x = region.x; x < region.x + region.width; ++x)
      e.push_back((f.flow_at(x, y) - net.truth(Vec2f(static_cast<float>(x), static_cast<float>(y)))).norm());
  std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(e.size() / 2), e.end());
  return {e[e.size() / 2], *std::max_element(e.begin(), e.end())};
}

}  // namespace

TEST_CASE("EdgeAwareFill repairs an unconfident region and keeps the rest bit for bit", "[flow][fill]") {
  using Keep = EdgeAwareFillOptions::Keep;
  const cv::Mat im0 = textured(), im1 = textured();  // the interpolation only reads the source frame's edges
  for (const Keep keep : {Keep::confidence, Keep::forward_backward}) {
    auto net = std::make_shared<AffineStandIn>();
    net->A << 1.02f, 0.01f, -0.01f, 1.02f;  // a slight zoom and rotation: an affine flow the interpolation can fit
    net->t = Vec2f(2.5f, -1.5f);
    net->hole = cv::Rect(50, 40, 50, 40);
    EdgeAwareFillOptions options;
    options.keep = keep;
    EdgeAwareFill<AffineStandIn> fill(net, options);
    const auto a = fill.prepare(view(im0));
    const auto b = fill.prepare(view(im1));
    const FlowField raw = net->estimate(a.net, b.net);
    const FlowField f = fill.estimate(a, b);
    INFO((keep == Keep::confidence ? "confidence" : "forward-backward"));
    // The hole (2000 pixels) and the few border rows and columns whose flow leaves the frame.
    CHECK(fill.filled_pixels() >= 2000);
    CHECK(fill.filled_pixels() < 3500);
    CHECK(fill.seeds() > 200);
    const auto [hole_median, hole_max] = errors(f, *net, net->hole);
    const auto [raw_median, raw_max] = errors(raw, *net, net->hole);
    CHECK(raw_median > 3.0);
    CHECK(hole_median < 0.1);
    CHECK(hole_max < 0.5);
    // Kept pixels: the estimator's flow exactly.
    const cv::Rect inner(10, 10, 30, 30);
    for (int y = inner.y; y < inner.y + inner.height; ++y)
      for (int x = inner.x; x < inner.x + inner.width; ++x) CHECK(f.flow_at(x, y) == raw.flow_at(x, y));
    // Confidence: the estimator's for the confidence rule; times the consistency factor (1 where exactly
    // consistent, < 0.3 in the hole, whose 0 flow is off the backward flow by several px) for forward-backward.
    CHECK(f.confidence_at(Vec2f(20, 20)).x() == Approx(1.0f).margin(1e-4));
    CHECK(f.confidence_at(Vec2f(75, 60)).x() == 0.0f);
  }
}

TEST_CASE("EdgeAwareFill leaves a pair without enough confident seeds as the estimator gave it", "[flow][fill]") {
  const cv::Mat im = textured();
  auto net = std::make_shared<AffineStandIn>();
  net->t = Vec2f(1.0f, 1.0f);
  net->hole = cv::Rect(0, 0, kW, kH - 1);  // only the last row is confident, and it is off the seed lattice
  EdgeAwareFillOptions options;
  options.keep = EdgeAwareFillOptions::Keep::confidence;  // (forward-backward would still scale the confidence)
  EdgeAwareFill<AffineStandIn> fill(net, options);
  const auto a = fill.prepare(view(im));
  const auto b = fill.prepare(view(im));
  const FlowField raw = net->estimate(a.net, b.net);
  const FlowField f = fill.estimate(a, b);
  CHECK(fill.filled_pixels() == 0);
  CHECK(f.flow == raw.flow);
  CHECK(f.confidence == raw.confidence);
}

TEST_CASE("EdgeAwareFill refuses a null estimator and meaningless settings", "[flow][fill]") {
  CHECK_THROWS_AS(EdgeAwareFill<AffineStandIn>(nullptr), Error);
  EdgeAwareFillOptions bad;
  bad.seed_step = 0;
  CHECK_THROWS_AS(EdgeAwareFill<AffineStandIn>(std::make_shared<AffineStandIn>(), bad), Error);
  bad = {};
  bad.consistency_px2 = 0.0f;
  CHECK_THROWS_AS(EdgeAwareFill<AffineStandIn>(std::make_shared<AffineStandIn>(), bad), Error);
}

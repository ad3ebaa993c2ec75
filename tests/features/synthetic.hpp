// SPDX-License-Identifier: BSD-3-Clause
// Test support: deterministic synthetic textured images for the feature tests.
#pragma once

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace flowslam::testing {

/// A `width`×`height` CV_8UC1 image of random filled rectangles, triangles and discs over low-frequency
/// noise (plenty of corners at every scale), slightly blurred so that edges are anti-aliased. With
/// `right_contrast` < 1, the right half's contrast is scaled by that factor (a smooth 64-px transition), so
/// that the strongest corners all sit on the left: the case where a spatially even distribution matters.
inline cv::Mat textured_image(int width, int height, unsigned seed, double right_contrast = 1.0) {
  cv::RNG rng(seed);
  cv::Mat low(height / 16 + 1, width / 16 + 1, CV_8UC1);
  rng.fill(low, cv::RNG::UNIFORM, 60, 190);
  cv::Mat img;
  cv::resize(low, img, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  // Mid-frequency blobs (4-px lattice): texture between the shapes.
  cv::Mat mid(height / 4 + 1, width / 4 + 1, CV_16SC1), mid_up;
  rng.fill(mid, cv::RNG::UNIFORM, -40, 41);
  cv::resize(mid, mid_up, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  cv::Mat sum;
  img.convertTo(sum, CV_16SC1);
  sum += mid_up;
  sum.convertTo(img, CV_8UC1);
  const int n_shapes = width * height / 400;
  for (int i = 0; i < n_shapes; ++i) {
    const cv::Point c(rng.uniform(0, width), rng.uniform(0, height));
    const int r = static_cast<int>(std::exp(rng.uniform(std::log(3.0), std::log(40.0))));
    const cv::Scalar g(rng.uniform(0, 256));
    switch (rng.uniform(0, 3)) {
      case 0:
        cv::rectangle(img, cv::Rect(c.x, c.y, r, rng.uniform(3, 2 * r + 4)), g, cv::FILLED);
        break;
      case 1: {
        const cv::Point pts[3] = {c, c + cv::Point(rng.uniform(-r, r + 1), rng.uniform(-r, r + 1)),
                                  c + cv::Point(rng.uniform(-r, r + 1), rng.uniform(-r, r + 1))};
        cv::fillConvexPoly(img, pts, 3, g, cv::LINE_AA);
        break;
      }
      default:
        cv::circle(img, c, r / 2 + 2, g, cv::FILLED, cv::LINE_AA);
    }
  }
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);
  if (right_contrast < 1.0) {
    cv::Mat f;
    img.convertTo(f, CV_32F);
    for (int y = 0; y < height; ++y) {
      auto* row = f.ptr<float>(y);
      for (int x = 0; x < width; ++x) {
        const double t = std::clamp((x - width / 2 + 32) / 64.0, 0.0, 1.0);
        const auto k = static_cast<float>(1.0 + t * (right_contrast - 1.0));
        row[x] = 128.0f + k * (row[x] - 128.0f);
      }
    }
    f.convertTo(img, CV_8UC1);
  }
  return img;
}

}  // namespace flowslam::testing

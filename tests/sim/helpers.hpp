// SPDX-License-Identifier: BSD-3-Clause
// Test helpers for sim/: small cameras, warping by flow, photometric error.
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/sim/sim.hpp"

namespace simtest {

namespace sim = flowslam::sim;

/// The spec with its camera scaled to width w (same field of view) and small textures.
inline sim::SequenceSpec small(sim::SequenceSpec s, int w, int h, int texture_size = 128) {
  const double k = static_cast<double>(w) / s.camera.width;
  s.camera.fx *= k;
  s.camera.fy *= k;
  s.camera.cx *= k;
  s.camera.cy *= k;
  s.camera.width = w;
  s.camera.height = h;
  s.scene.texture_size = texture_size;
  return s;
}

/// The same spec without noise, darkness, blur, illumination change or moving bodies.
inline sim::SequenceSpec clean(sim::SequenceSpec s) {
  s.conditions = sim::Conditions{};
  s.scene.dynamic_objects = 0;
  return s;
}

/// Image j sampled at (u + du, v + dv) (bilinear): should reproduce image i on valid pixels.
inline cv::Mat warp_back(const cv::Mat& image_j, const cv::Mat& flow) {
  cv::Mat map(flow.size(), CV_32FC2);
  for (int v = 0; v < flow.rows; ++v)
    for (int u = 0; u < flow.cols; ++u) {
      const cv::Vec2f f = flow.at<cv::Vec2f>(v, u);
      map.at<cv::Vec2f>(v, u) = cv::Vec2f(static_cast<float>(u) + f[0], static_cast<float>(v) + f[1]);
    }
  cv::Mat out;
  cv::remap(image_j, out, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

/// Mean |a − b| over mask != 0 (gray levels).
inline double masked_mae(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  cv::Mat fa, fb, d;
  a.convertTo(fa, CV_32F);
  b.convertTo(fb, CV_32F);
  cv::absdiff(fa, fb, d);
  return cv::mean(d, mask)[0];
}

inline std::uint64_t mat_hash(const cv::Mat& m) {
  std::uint64_t h = 1469598103934665603ULL;
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  for (std::size_t i = 0; i < c.total() * c.elemSize(); ++i) h = (h ^ c.data[i]) * 1099511628211ULL;
  return h;
}

}  // namespace simtest

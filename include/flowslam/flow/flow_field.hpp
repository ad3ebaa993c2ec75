// SPDX-License-Identifier: BSD-3-Clause
// flowslam/flow: a dense full-resolution flow field with per-axis confidence, its sampling helpers, and a gray view.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A read-only view of an 8-bit grayscale image (row-major, `stride` bytes between rows; not owned).
struct GrayImageView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride = 0;  ///< bytes per row (≥ width)

  GrayImageView() = default;
  GrayImageView(const std::uint8_t* d, int w, int h, std::ptrdiff_t s = 0) : data(d), width(w), height(h), stride(s > 0 ? s : w) {}
  [[nodiscard]] std::uint8_t at(int x, int y) const { return data[y * stride + x]; }
  [[nodiscard]] bool empty() const noexcept { return data == nullptr || width <= 0 || height <= 0; }
};

/// The confidence scale of the project's estimators: b0 = 2 / ln(1/0.3) = 1.661 px, so that c = exp(−b/b0) is 0.3
/// exactly at b = 2 px (the paper's local-mapping confidence gate; FlowGRUNet's c of its Laplace scale b, and the
/// forward-backward and oracle confidences of an axis error, `confidence_of_error`).
inline const float kConfidenceB0 = static_cast<float>(2.0 / std::log(1.0 / 0.3));

/// c = exp(−|e| / b0) of an axis error (or Laplace scale) e in px: above 0.3 exactly where |e| < 2 px.
[[nodiscard]] inline float confidence_of_error(float e) { return std::exp(-std::abs(e) / kConfidenceB0); }

/// Dense optical flow from a frame `from` to a frame `to` at the frames' full resolution.
///
/// Conventions (those of OpenCV, KITTI and tools/training/flowgru.py): integer (x, y) is the centre of pixel (x, y),
/// x right, y down; the flow is forward, I_from(p) ≈ I_to(p + flow(p)), in pixels. Both maps are stored planar
/// (channel 0 = x, channel 1 = y), row-major: value (c, y, x) at `(c·height + y)·width + x`. `confidence` is per
/// axis in [0, 1] (1 = sure); what it means is the estimator's (FlowGRUNet: exp(−b/b0) of the predicted Laplace
/// scale b; DisFlow: 1 or a forward-backward consistency score).
struct FlowField {
  int width = 0;
  int height = 0;
  std::vector<float> flow;        ///< 2 × height × width, px
  std::vector<float> confidence;  ///< 2 × height × width, [0, 1]
  int iterations = 0;             ///< update iterations the estimator used (0 for non-iterative ones)

  /// Resizes both maps to 2 × h × w (memory is kept when the size repeats).
  void resize(int w, int h) {
    width = w;
    height = h;
    const auto n = static_cast<std::size_t>(2) * static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    flow.resize(n);
    confidence.resize(n);
  }
  [[nodiscard]] bool empty() const noexcept { return width <= 0 || height <= 0; }
  [[nodiscard]] std::size_t plane() const noexcept { return static_cast<std::size_t>(width) * static_cast<std::size_t>(height); }

  /// The stored flow at integer pixel (x, y).
  [[nodiscard]] Vec2f flow_at(int x, int y) const {
    const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
    return {flow[i], flow[plane() + i]};
  }
  /// Bilinear flow at a sub-pixel position (pixel-centre convention; positions outside are clamped to the border).
  [[nodiscard]] Vec2f flow_at(const Vec2f& p) const { return sample(flow, p); }
  /// Bilinear per-axis confidence at a sub-pixel position (clamped to the border).
  [[nodiscard]] Vec2f confidence_at(const Vec2f& p) const { return sample(confidence, p); }

 private:
  [[nodiscard]] Vec2f sample(const std::vector<float>& m, const Vec2f& p) const {
    if (empty()) throw Error("FlowField: sampling an empty field");
    const float x = std::clamp(p.x(), 0.0f, static_cast<float>(width - 1));
    const float y = std::clamp(p.y(), 0.0f, static_cast<float>(height - 1));
    const int x0 = std::min(static_cast<int>(x), std::max(width - 2, 0));
    const int y0 = std::min(static_cast<int>(y), std::max(height - 2, 0));
    const int x1 = std::min(x0 + 1, width - 1);
    const int y1 = std::min(y0 + 1, height - 1);
    const float ax = x - static_cast<float>(x0);
    const float ay = y - static_cast<float>(y0);
    Vec2f out;
    for (int c = 0; c < 2; ++c) {
      const float* d = m.data() + static_cast<std::size_t>(c) * plane();
      const auto at = [&](int yy, int xx) { return d[static_cast<std::size_t>(yy) * static_cast<std::size_t>(width) + static_cast<std::size_t>(xx)]; };
      out[c] = (1.0f - ay) * ((1.0f - ax) * at(y0, x0) + ax * at(y0, x1)) + ay * ((1.0f - ax) * at(y1, x0) + ax * at(y1, x1));
    }
    return out;
  }
};

FLOWSLAM_END_NAMESPACE

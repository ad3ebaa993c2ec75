// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: closed planar centre-lines (arc-length parametrised) that camera motions follow and
// scene builders keep clear of obstacles.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// A closed curve in the ground plane (x, y of the z-up scene frame), stored as a dense polyline
/// (≈ 2 cm spacing) with cumulative arc length; queries wrap around modulo the length.
class Path {
 public:
  Path() = default;

  /// Rounded rectangle centred at `center`, side lengths `lx`×`ly`, corner radius `radius`,
  /// traversed counter-clockwise starting mid-way along the bottom side.
  [[nodiscard]] static Path rounded_rectangle(const Vec2d& center, double lx, double ly, double radius) {
    FLOWSLAM_ASSERT(radius > 0.0 && 2.0 * radius <= std::min(lx, ly), "bad rounded rectangle");
    const double hx = lx / 2 - radius, hy = ly / 2 - radius;
    std::vector<Vec2d> pts;
    const double step = 0.02;
    auto line = [&](const Vec2d& a, const Vec2d& b) {
      const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step)));
      for (int i = 0; i < n; ++i) pts.push_back(a + (b - a) * (static_cast<double>(i) / n));
    };
    auto arc = [&](const Vec2d& c, double a0) {
      const int n = std::max(4, static_cast<int>(std::ceil(radius * 1.5707963267948966 / step)));
      for (int i = 0; i < n; ++i) {
        const double a = a0 + 1.5707963267948966 * static_cast<double>(i) / n;
        pts.push_back(c + radius * Vec2d(std::cos(a), std::sin(a)));
      }
    };
    const Vec2d c = center;
    line(c + Vec2d(0, -ly / 2), c + Vec2d(hx, -ly / 2));
    arc(c + Vec2d(hx, -hy), -1.5707963267948966);
    line(c + Vec2d(lx / 2, -hy), c + Vec2d(lx / 2, hy));
    arc(c + Vec2d(hx, hy), 0.0);
    line(c + Vec2d(hx, ly / 2), c + Vec2d(-hx, ly / 2));
    arc(c + Vec2d(-hx, hy), 1.5707963267948966);
    line(c + Vec2d(-lx / 2, hy), c + Vec2d(-lx / 2, -hy));
    arc(c + Vec2d(-hx, -hy), 3.141592653589793);
    line(c + Vec2d(-hx, -ly / 2), c + Vec2d(0, -ly / 2));
    return Path(std::move(pts));
  }

  /// A smooth closed curve r(θ) = r0 · (1 + Σ_k a_k cos(kθ + φ_k)), k = 2..4, in an ellipse of radii
  /// `rx`, `ry` (random wobble of relative amplitude ≤ `wobble`).
  [[nodiscard]] static Path wobbly_loop(const Vec2d& center, double rx, double ry, double wobble, Rng& rng) {
    double a[5] = {0, 0, 0, 0, 0}, ph[5] = {0, 0, 0, 0, 0};
    for (int k = 2; k <= 4; ++k) {
      a[k] = wobble * rng.uniform(0.3, 1.0) / (k - 1);
      ph[k] = rng.uniform(0.0, 6.283185307179586);
    }
    std::vector<Vec2d> pts;
    const int n = static_cast<int>(std::ceil(6.283185307179586 * std::max(rx, ry) / 0.02));
    for (int i = 0; i < n; ++i) {
      const double th = 6.283185307179586 * i / n - 1.5707963267948966;
      double r = 1.0;
      for (int k = 2; k <= 4; ++k) r += a[k] * std::cos(k * th + ph[k]);
      pts.push_back(center + r * Vec2d(rx * std::cos(th), ry * std::sin(th)));
    }
    return Path(std::move(pts));
  }

  [[nodiscard]] double length() const noexcept { return length_; }

  /// Point at arc length `s` (wraps).
  [[nodiscard]] Vec2d point(double s) const {
    const auto [i, f] = locate(s);
    const std::size_t j = (i + 1) % pts_.size();
    return pts_[i] + f * (pts_[j] - pts_[i]);
  }

  /// Unit direction of travel at `s`, smoothed over ±`window` metres (central chord).
  [[nodiscard]] Vec2d tangent(double s, double window = 0.5) const {
    const Vec2d d = point(s + window) - point(s - window);
    return d / std::max(1e-12, d.norm());
  }

  /// Left normal of tangent(s).
  [[nodiscard]] Vec2d normal(double s, double window = 0.5) const {
    const Vec2d t = tangent(s, window);
    return Vec2d(-t.y(), t.x());
  }

  /// Signed curvature (1/m, positive = turning left), from heading change over ±`window`.
  [[nodiscard]] double curvature(double s, double window = 1.0) const {
    const Vec2d a = tangent(s - window, window), b = tangent(s + window, window);
    const double dth = std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));
    return dth / (2.0 * window);
  }

  /// Distance from `p` to the polyline.
  [[nodiscard]] double distance(const Vec2d& p) const {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < pts_.size(); i += 4) best = std::min(best, (pts_[i] - p).squaredNorm());
    return std::sqrt(best);
  }

  /// Axis-aligned bounds of the curve: (min, max).
  [[nodiscard]] std::pair<Vec2d, Vec2d> bounds() const {
    Vec2d lo = pts_.front(), hi = pts_.front();
    for (const auto& p : pts_) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    return {lo, hi};
  }

 private:
  explicit Path(std::vector<Vec2d> pts) : pts_(std::move(pts)) {
    cum_.resize(pts_.size() + 1);
    cum_[0] = 0.0;
    for (std::size_t i = 0; i < pts_.size(); ++i) cum_[i + 1] = cum_[i] + (pts_[(i + 1) % pts_.size()] - pts_[i]).norm();
    length_ = cum_.back();
  }

  [[nodiscard]] std::pair<std::size_t, double> locate(double s) const {
    double w = std::fmod(s, length_);
    if (w < 0) w += length_;
    const auto it = std::upper_bound(cum_.begin(), cum_.end(), w);
    std::size_t i = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, (it - cum_.begin()) - 1));
    if (i >= pts_.size()) i = pts_.size() - 1;
    const double seg = cum_[i + 1] - cum_[i];
    return {i, seg > 0 ? (w - cum_[i]) / seg : 0.0};
  }

  std::vector<Vec2d> pts_;
  std::vector<double> cum_;
  double length_ = 0.0;
};

}  // namespace sim
FLOWSLAM_END_NAMESPACE

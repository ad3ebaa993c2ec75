// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry/camera: the CameraModel concept and helpers shared by the camera models.
#pragma once

#include <cmath>
#include <concepts>
#include <limits>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flowslam/core/types.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A central camera: maps points in the camera frame (x right, y down, z forward) to pixels and back.
///
/// Contract. `project<T>(p_cam)` is the raw projection, templated on the scalar so that `ceres::Jet`
/// flows through it (the intrinsics are stored as double and cast to T); it does no domain check and
/// its value is meaningless outside the model's valid domain. `project_checked(p_cam)` is the checked
/// form and returns `std::nullopt` outside that domain (behind the camera for pinhole models, beyond
/// the monotone range of the distortion polynomial, at the centre of projection). The
/// `project(p_cam, J_pix_pcam, J_pix_params*)` overload returns the same pixel as `project<double>`
/// and fills the analytic 2×3 Jacobian (and the 2×kNumParams one when the pointer is non-null).
/// `unproject(pixel)` returns the **unit-norm** bearing in the camera frame, or `std::nullopt` when
/// the pixel has no pre-image in the valid domain (a unit bearing, not z = 1, so that fisheye rays
/// beyond 90° are representable). `undistort_points` maps raw pixels to pixels of the ideal pinhole
/// with the same K (ORB-SLAM3 Frame::UndistortKeyPoints); pixels without a z > 0 pre-image come back
/// as NaN, so the output stays index-aligned with the input. `params()` lists the intrinsics in the
/// order the constructor takes them; `scaled(sx, sy)` is the same lens after resizing the image by
/// (sx, sy) (ORB-SLAM3 Camera.newWidth / newHeight). Every model ends with
/// `static_assert(CameraModel<Model>)`.
template <typename C>
concept CameraModel = requires(const C& cam, const Vec3d& p_cam, const Vec2d& pixel,
                               const std::vector<Vec2d>& pixels, Mat<double, 2, 3>& J_pix_pcam, double s) {
  { C::kNumParams } -> std::convertible_to<int>;
  { C::name() } -> std::convertible_to<std::string_view>;
  { cam.template project<double>(p_cam) } -> std::same_as<Vec2d>;
  { cam.project(p_cam, J_pix_pcam) } -> std::same_as<Vec2d>;
  { cam.project(p_cam, J_pix_pcam, static_cast<Mat<double, 2, C::kNumParams>*>(nullptr)) } -> std::same_as<Vec2d>;
  { cam.project_checked(p_cam) } -> std::same_as<std::optional<Vec2d>>;
  { cam.unproject(pixel) } -> std::same_as<std::optional<Vec3d>>;
  { cam.undistort_points(pixels) } -> std::same_as<std::vector<Vec2d>>;
  { cam.width() } -> std::same_as<int>;
  { cam.height() } -> std::same_as<int>;
  { cam.K() } -> std::same_as<Mat3d>;
  { cam.params() } -> std::same_as<Eigen::Matrix<double, C::kNumParams, 1>>;
  { cam.scaled(s, s) } -> std::same_as<C>;
};

namespace detail {

/// Evaluates the polynomial c[0] + c[1] x + ... (Horner).
inline double poly_eval(const std::vector<double>& c, double x) {
  double v = 0.0;
  for (auto it = c.rbegin(); it != c.rend(); ++it) v = v * x + *it;
  return v;
}

/// All real roots of the polynomial `c` in [lo, hi], ascending. Roots are isolated by the roots of
/// the derivative (found recursively), so the polynomial is monotone between consecutive break points
/// and each sign change is refined by bisection. Meant for the tiny (degree ≤ 4) polynomials that
/// bound a lens model's valid domain; multiple roots without a sign change are not reported.
inline std::vector<double> poly_roots_in(std::vector<double> c, double lo, double hi) {
  while (!c.empty() && c.back() == 0.0) c.pop_back();
  std::vector<double> roots;
  if (c.size() <= 1) return roots;
  std::vector<double> dc(c.size() - 1);
  for (std::size_t i = 1; i < c.size(); ++i) dc[i - 1] = static_cast<double>(i) * c[i];
  std::vector<double> breaks{lo};
  for (const double r : poly_roots_in(dc, lo, hi))
    if (r > lo && r < hi) breaks.push_back(r);
  breaks.push_back(hi);
  for (std::size_t i = 0; i + 1 < breaks.size(); ++i) {
    double a = breaks[i], b = breaks[i + 1];
    double fa = poly_eval(c, a);
    const double fb = poly_eval(c, b);
    if (fa == 0.0) {
      if (roots.empty() || roots.back() != a) roots.push_back(a);
      continue;
    }
    if (fb == 0.0 || (fa < 0.0) == (fb < 0.0)) {
      if (fb == 0.0 && i + 2 == breaks.size()) roots.push_back(b);
      continue;
    }
    for (int it = 0; it < 200 && b - a > 1e-15 * (1.0 + std::abs(b)); ++it) {
      const double m = 0.5 * (a + b);
      const double fm = poly_eval(c, m);
      if ((fm < 0.0) == (fa < 0.0)) {
        a = m;
        fa = fm;
      } else {
        b = m;
      }
    }
    roots.push_back(0.5 * (a + b));
  }
  return roots;
}

/// The smallest q in (0, hi] where the polynomial `c` (with c(0) > 0) stops being positive, or +inf.
inline double first_nonpositive(const std::vector<double>& c, double hi) {
  for (const double r : poly_roots_in(c, 0.0, hi))
    if (r > 0.0) return r;
  return std::numeric_limits<double>::infinity();
}

inline Vec2d nan_pixel() { return Vec2d::Constant(std::numeric_limits<double>::quiet_NaN()); }

}  // namespace detail

namespace detail {
/// K from the four intrinsics that both models store first in params(): fx fy cx cy.
template <typename Params>
[[nodiscard]] Mat3d intrinsic_matrix(const Params& p) {
  Mat3d K = Mat3d::Identity();
  K(0, 0) = p[0];
  K(1, 1) = p[1];
  K(0, 2) = p[2];
  K(1, 2) = p[3];
  return K;
}
/// The intrinsics after resizing the image by (sx, sy): fx, cx scale by sx and fy, cy by sy, as ORB-SLAM3's Settings
/// does for Camera.newWidth / newHeight (ignoring cv::resize's half-pixel shift, as it does). Distortion acts on
/// normalized coordinates and is unchanged.
template <typename Params>
[[nodiscard]] Params scale_intrinsics(Params p, double sx, double sy) {
  p[0] *= sx;
  p[1] *= sy;
  p[2] *= sx;
  p[3] *= sy;
  return p;
}
}  // namespace detail

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry/camera: pinhole camera with OpenCV radial-tangential distortion (k1 k2 p1 p2 [k3]).
#pragma once

#include <cmath>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/camera/concepts.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Radial-tangential coefficients in OpenCV's order; designated initializers read well:
/// `PinholeRadtan(w, h, fx, fy, cx, cy, {.k1 = -0.28, .k2 = 0.07})`.
struct RadtanDistortion {
  double k1 = 0.0;
  double k2 = 0.0;
  double p1 = 0.0;
  double p2 = 0.0;
  double k3 = 0.0;
};

/// Pinhole camera with the OpenCV / ORB-SLAM3 "PinHole" radial-tangential distortion.
///
/// With the normalized point m = (x/z, y/z), r² = |m|²:
///   m_d = m (1 + k1 r² + k2 r⁴ + k3 r⁶) + (2 p1 mx my + p2 (r² + 2 mx²), p1 (r² + 2 my²) + 2 p2 mx my)
///   pixel = (fx m_d.x + cx, fy m_d.y + cy)                                  (OpenCV calib3d docs)
/// All distortion coefficients zero gives the plain pinhole. Parameter order (params(), kNumParams = 9):
/// fx fy cx cy k1 k2 p1 p2 k3, i.e. OpenCV's distortion-vector order after the four intrinsics.
///
/// Valid domain: z > 0 and r ≤ r_max, where r_max is the first radius at which the radial distortion
/// r (1 + k1 r² + k2 r⁴ + k3 r⁶) stops increasing (+inf when it never does; the tangential terms are
/// ignored in this bound). Beyond r_max the image folds back and unprojection is ambiguous.
class PinholeRadtan {
 public:
  static constexpr int kNumParams = 9;
  using Params = Eigen::Matrix<double, kNumParams, 1>;

  using Distortion = RadtanDistortion;

  PinholeRadtan(int width, int height, double fx, double fy, double cx, double cy, const Distortion& d = {})
      : PinholeRadtan(width, height, (Params() << fx, fy, cx, cy, d.k1, d.k2, d.p1, d.p2, d.k3).finished()) {}

  /// From params() order: fx fy cx cy k1 k2 p1 p2 k3.
  PinholeRadtan(int width, int height, const Params& params) : width_(width), height_(height), params_(params) {
    // d/dr [r (1 + k1 r² + k2 r⁴ + k3 r⁶)] as a polynomial in q = r²; searched up to r = 1000 (89.94°).
    r2_max_ = detail::first_nonpositive({1.0, 3.0 * k1(), 5.0 * k2(), 7.0 * k3()}, 1e6);
  }

  static constexpr std::string_view name() { return "PinHole"; }  ///< ORB-SLAM3 Camera.type

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] Params params() const { return params_; }
  [[nodiscard]] double fx() const { return params_[0]; }
  [[nodiscard]] double fy() const { return params_[1]; }
  [[nodiscard]] double cx() const { return params_[2]; }
  [[nodiscard]] double cy() const { return params_[3]; }
  [[nodiscard]] double k1() const { return params_[4]; }
  [[nodiscard]] double k2() const { return params_[5]; }
  [[nodiscard]] double p1() const { return params_[6]; }
  [[nodiscard]] double p2() const { return params_[7]; }
  [[nodiscard]] double k3() const { return params_[8]; }
  [[nodiscard]] bool has_distortion() const { return params_.tail<5>().cwiseAbs().maxCoeff() != 0.0; }
  /// Largest normalized radius of the valid domain (+inf when the distortion is monotone everywhere).
  [[nodiscard]] double max_normalized_radius() const { return std::sqrt(r2_max_); }

  [[nodiscard]] Mat3d K() const { return detail::intrinsic_matrix(params_); }

  /// The same lens after resizing the image by (sx, sy): fx, cx scale by sx and fy, cy by sy, as ORB-SLAM3's
  /// Settings does for Camera.newWidth / newHeight (it ignores the half-pixel shift of cv::resize; so do we).
  /// The size is rounded to the nearest pixel. Distortion acts on normalized coordinates and is unchanged.
  [[nodiscard]] PinholeRadtan scaled(double sx, double sy) const {
    return {static_cast<int>(std::lround(width_ * sx)), static_cast<int>(std::lround(height_ * sy)),
            detail::scale_intrinsics(params_, sx, sy)};
  }
  /// scaled() to an exact new image size (ORB-SLAM3: scale = newWidth / width, newHeight / height).
  [[nodiscard]] PinholeRadtan resized(int new_width, int new_height) const {
    PinholeRadtan c = scaled(static_cast<double>(new_width) / width_, static_cast<double>(new_height) / height_);
    c.width_ = new_width;
    c.height_ = new_height;
    return c;
  }

  /// Raw projection; precondition z > 0 (no check: use project_checked). Scalar-generic for ceres::Jet.
  template <typename T>
  [[nodiscard]] Vec2<T> project(const Vec3<T>& p_cam) const {
    const T mx = p_cam.x() / p_cam.z();
    const T my = p_cam.y() / p_cam.z();
    const T r2 = mx * mx + my * my;
    const T radial = T(1) + r2 * (T(k1()) + r2 * (T(k2()) + r2 * T(k3())));
    const T two_mxy = T(2) * mx * my;
    const T dx = mx * radial + T(p1()) * two_mxy + T(p2()) * (r2 + T(2) * mx * mx);
    const T dy = my * radial + T(p1()) * (r2 + T(2) * my * my) + T(p2()) * two_mxy;
    return Vec2<T>(T(fx()) * dx + T(cx()), T(fy()) * dy + T(cy()));
  }

  /// Projection with the analytic Jacobians d pixel / d p_cam (2×3) and, if non-null, d pixel / d params.
  Vec2d project(const Vec3d& p_cam, Mat<double, 2, 3>& J_pix_pcam,
                Mat<double, 2, kNumParams>* J_pix_params = nullptr) const {
    const double iz = 1.0 / p_cam.z();
    const Vec2d m(p_cam.x() * iz, p_cam.y() * iz);
    Mat2d J_d_m;
    const Vec2d d = distort(m, &J_d_m);
    Mat<double, 2, 3> J_m_pcam;
    J_m_pcam << iz, 0.0, -m.x() * iz, 0.0, iz, -m.y() * iz;
    const Mat2d F = Eigen::Vector2d(fx(), fy()).asDiagonal();
    J_pix_pcam = F * J_d_m * J_m_pcam;
    if (J_pix_params != nullptr) {
      const double r2 = m.squaredNorm();
      const double mx = m.x(), my = m.y();
      auto& J = *J_pix_params;
      J.setZero();
      J(0, 0) = d.x();
      J(1, 1) = d.y();
      J(0, 2) = 1.0;
      J(1, 3) = 1.0;
      J(0, 4) = fx() * mx * r2;                    // k1
      J(1, 4) = fy() * my * r2;
      J(0, 5) = fx() * mx * r2 * r2;               // k2
      J(1, 5) = fy() * my * r2 * r2;
      J(0, 6) = fx() * 2.0 * mx * my;              // p1
      J(1, 6) = fy() * (r2 + 2.0 * my * my);
      J(0, 7) = fx() * (r2 + 2.0 * mx * mx);       // p2
      J(1, 7) = fy() * 2.0 * mx * my;
      J(0, 8) = fx() * mx * r2 * r2 * r2;          // k3
      J(1, 8) = fy() * my * r2 * r2 * r2;
    }
    return {fx() * d.x() + cx(), fy() * d.y() + cy()};
  }

  /// Projection, or nullopt outside the valid domain (z ≤ 0, or normalized radius beyond r_max).
  [[nodiscard]] std::optional<Vec2d> project_checked(const Vec3d& p_cam) const {
    if (!(p_cam.z() > 0.0)) return std::nullopt;
    const Vec2d m = p_cam.head<2>() / p_cam.z();
    if (!(m.squaredNorm() <= r2_max_)) return std::nullopt;
    return project<double>(p_cam);
  }

  /// Unit-norm bearing of a raw pixel, or nullopt when the Newton inversion of the distortion does not
  /// converge inside the valid domain. Newton's method (quadratic convergence, a handful of iterations
  /// to 1e-14) is used instead of cv::undistortPoints, whose default (what ORB-SLAM3 calls) stops after 5
  /// fixed-point iterations: 0.57 px off at the corners of EuRoC's 752×480 images (see test_camera.cpp).
  [[nodiscard]] std::optional<Vec3d> unproject(const Vec2d& pixel) const {
    const auto m = undistort_normalized(pixel);
    if (!m) return std::nullopt;
    return Vec3d(m->x(), m->y(), 1.0).normalized();
  }

  /// Raw pixels → pixels of the ideal pinhole with the same K (ORB-SLAM3 Frame::UndistortKeyPoints).
  /// Pixels that cannot be undistorted come back as NaN.
  [[nodiscard]] std::vector<Vec2d> undistort_points(const std::vector<Vec2d>& pixels) const {
    std::vector<Vec2d> out;
    out.reserve(pixels.size());
    for (const Vec2d& px : pixels) {
      const auto m = undistort_normalized(px);
      out.push_back(m ? Vec2d(fx() * m->x() + cx(), fy() * m->y() + cy()) : detail::nan_pixel());
    }
    return out;
  }

  /// Normalized undistorted coordinates (z = 1) of a raw pixel, or nullopt (see unproject).
  [[nodiscard]] std::optional<Vec2d> undistort_normalized(const Vec2d& pixel) const {
    const Vec2d m_d((pixel.x() - cx()) / fx(), (pixel.y() - cy()) / fy());
    if (!m_d.allFinite()) return std::nullopt;
    if (!has_distortion()) return m_d;
    Vec2d m = m_d;
    for (int it = 0; it < kMaxNewtonIterations; ++it) {
      Mat2d J;
      const Vec2d e = distort(m, &J) - m_d;
      if (e.norm() <= kNewtonTolerance) break;
      const double det = J(0, 0) * J(1, 1) - J(0, 1) * J(1, 0);
      if (!(std::abs(det) > 1e-12)) return std::nullopt;
      m -= Vec2d(J(1, 1) * e.x() - J(0, 1) * e.y(), -J(1, 0) * e.x() + J(0, 0) * e.y()) / det;
      if (!m.allFinite()) return std::nullopt;
    }
    if (!((distort(m, nullptr) - m_d).norm() <= kAcceptTolerance) || !(m.squaredNorm() <= r2_max_))
      return std::nullopt;
    return m;
  }

 private:
  static constexpr int kMaxNewtonIterations = 30;
  static constexpr double kNewtonTolerance = 1e-14;  // normalized units
  static constexpr double kAcceptTolerance = 1e-10;  // ≈ 1e-7 px for f ≈ 500

  /// Distortion of a normalized point, with the 2×2 Jacobian d m_d / d m when requested.
  Vec2d distort(const Vec2d& m, Mat2d* J_d_m) const {
    const double mx = m.x(), my = m.y();
    const double r2 = mx * mx + my * my;
    const double radial = 1.0 + r2 * (k1() + r2 * (k2() + r2 * k3()));
    if (J_d_m != nullptr) {
      const double dradial_dr2 = k1() + r2 * (2.0 * k2() + 3.0 * r2 * k3());
      auto& J = *J_d_m;
      J(0, 0) = radial + 2.0 * mx * mx * dradial_dr2 + 2.0 * p1() * my + 6.0 * p2() * mx;
      J(0, 1) = 2.0 * mx * my * dradial_dr2 + 2.0 * p1() * mx + 2.0 * p2() * my;
      J(1, 0) = 2.0 * mx * my * dradial_dr2 + 2.0 * p1() * mx + 2.0 * p2() * my;
      J(1, 1) = radial + 2.0 * my * my * dradial_dr2 + 6.0 * p1() * my + 2.0 * p2() * mx;
    }
    return {mx * radial + 2.0 * p1() * mx * my + p2() * (r2 + 2.0 * mx * mx),
            my * radial + p1() * (r2 + 2.0 * my * my) + 2.0 * p2() * mx * my};
  }

  int width_;
  int height_;
  Params params_;
  double r2_max_;  ///< squared normalized radius bounding the valid domain
};

static_assert(CameraModel<PinholeRadtan>);

FLOWSLAM_END_NAMESPACE

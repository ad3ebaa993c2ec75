// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry/camera: Kannala-Brandt equidistant fisheye (OpenCV fisheye, ORB-SLAM3 KannalaBrandt8).
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/camera/concepts.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Kannala-Brandt coefficients k1..k4 (OpenCV fisheye order).
struct KannalaBrandtDistortion {
  double k1 = 0.0;
  double k2 = 0.0;
  double k3 = 0.0;
  double k4 = 0.0;
};

/// Kannala-Brandt fisheye model with four coefficients (Kannala & Brandt, PAMI 2006; the OpenCV
/// cv::fisheye model and ORB-SLAM3's KannalaBrandt8).
///
/// With r = |(x, y)| and θ = atan2(r, z), the angle between the ray and the optical axis:
///   θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸),   pixel = (fx θ_d x / r + cx, fy θ_d y / r + cy).
/// Parameter order (params(), kNumParams = 8): fx fy cx cy k1 k2 k3 k4.
///
/// Valid domain: p_cam ≠ 0 and θ < θ_max, where θ_max is the first angle at which θ_d(θ) stops
/// increasing, capped at π. Points behind the camera (θ > 90°) are valid when θ_max allows it.
class KannalaBrandt {
 public:
  static constexpr int kNumParams = 8;
  using Params = Eigen::Matrix<double, kNumParams, 1>;

  using Distortion = KannalaBrandtDistortion;

  KannalaBrandt(int width, int height, double fx, double fy, double cx, double cy, const Distortion& d = {})
      : KannalaBrandt(width, height, (Params() << fx, fy, cx, cy, d.k1, d.k2, d.k3, d.k4).finished()) {}

  /// From params() order: fx fy cx cy k1 k2 k3 k4.
  KannalaBrandt(int width, int height, const Params& params) : width_(width), height_(height), params_(params) {
    // dθ_d/dθ as a polynomial in q = θ², searched over θ ∈ (0, π].
    constexpr double kPi = std::numbers::pi;
    const double q = detail::first_nonpositive({1.0, 3.0 * k1(), 5.0 * k2(), 7.0 * k3(), 9.0 * k4()}, kPi * kPi);
    theta_max_ = std::min(std::sqrt(q), kPi);
    theta_d_max_ = distort_angle(theta_max_);
  }

  static constexpr std::string_view name() { return "KannalaBrandt8"; }  ///< ORB-SLAM3 Camera.type

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] Params params() const { return params_; }
  [[nodiscard]] double fx() const { return params_[0]; }
  [[nodiscard]] double fy() const { return params_[1]; }
  [[nodiscard]] double cx() const { return params_[2]; }
  [[nodiscard]] double cy() const { return params_[3]; }
  [[nodiscard]] double k1() const { return params_[4]; }
  [[nodiscard]] double k2() const { return params_[5]; }
  [[nodiscard]] double k3() const { return params_[6]; }
  [[nodiscard]] double k4() const { return params_[7]; }
  /// Largest ray angle (rad) of the valid domain.
  [[nodiscard]] double max_theta() const { return theta_max_; }

  [[nodiscard]] Mat3d K() const { return detail::intrinsic_matrix(params_); }

  /// The same lens after resizing the image by (sx, sy); see PinholeRadtan::scaled (ORB-SLAM3 Settings).
  [[nodiscard]] KannalaBrandt scaled(double sx, double sy) const {
    return {static_cast<int>(std::lround(width_ * sx)), static_cast<int>(std::lround(height_ * sy)),
            detail::scale_intrinsics(params_, sx, sy)};
  }
  [[nodiscard]] KannalaBrandt resized(int new_width, int new_height) const {
    KannalaBrandt c = scaled(static_cast<double>(new_width) / width_, static_cast<double>(new_height) / height_);
    c.width_ = new_width;
    c.height_ = new_height;
    return c;
  }

  /// Raw projection; precondition p_cam in the valid domain (no check). Scalar-generic for ceres::Jet.
  /// On the optical axis (r ≤ 1e-12 z) it uses the limit θ_d / r → 1 / z, which keeps Jets finite.
  template <typename T>
  [[nodiscard]] Vec2<T> project(const Vec3<T>& p_cam) const {
    using std::atan2;
    using std::sqrt;
    const T r2 = p_cam.x() * p_cam.x() + p_cam.y() * p_cam.y();
    T s;
    if (r2 <= T(kAxisRatio2) * p_cam.z() * p_cam.z()) {
      s = T(1) / p_cam.z();
    } else {
      const T r = sqrt(r2);
      const T theta = atan2(r, p_cam.z());
      const T t2 = theta * theta;
      s = theta * (T(1) + t2 * (T(k1()) + t2 * (T(k2()) + t2 * (T(k3()) + t2 * T(k4()))))) / r;
    }
    return Vec2<T>(T(fx()) * s * p_cam.x() + T(cx()), T(fy()) * s * p_cam.y() + T(cy()));
  }

  /// Projection with the analytic Jacobians d pixel / d p_cam (2×3) and, if non-null, d pixel / d params.
  Vec2d project(const Vec3d& p_cam, Mat<double, 2, 3>& J_pix_pcam,
                Mat<double, 2, kNumParams>* J_pix_params = nullptr) const {
    const double x = p_cam.x(), y = p_cam.y(), z = p_cam.z();
    const double r2 = x * x + y * y;
    double s, A, ds_dz;
    Eigen::Vector4d theta_pow_over_r = Eigen::Vector4d::Zero();  // θ³/r, θ⁵/r, θ⁷/r, θ⁹/r
    if (r2 <= kAxisRatio2 * z * z) {
      s = 1.0 / z;
      A = 0.0;  // the exact limit 2 (k1 − 1/3) / z³ multiplies r² ≤ 1e-24 z² and is dropped
      ds_dz = -1.0 / (z * z);
    } else {
      const double r = std::sqrt(r2);
      const double theta = std::atan2(r, z);
      const double rho2 = r2 + z * z;
      const double d = distort_angle(theta);
      const double dd = distort_angle_derivative(theta);
      s = d / r;
      A = (dd * z / rho2 - s) / r2;  // d s / d x = x A, d s / d y = y A
      ds_dz = -dd / rho2;
      const double t2 = theta * theta;
      theta_pow_over_r[0] = theta * t2 / r;
      for (int i = 1; i < 4; ++i) theta_pow_over_r[i] = theta_pow_over_r[i - 1] * t2;
    }
    J_pix_pcam << fx() * (s + x * x * A), fx() * x * y * A, fx() * x * ds_dz,  //
        fy() * x * y * A, fy() * (s + y * y * A), fy() * y * ds_dz;
    if (J_pix_params != nullptr) {
      auto& J = *J_pix_params;
      J.setZero();
      J(0, 0) = s * x;
      J(1, 1) = s * y;
      J(0, 2) = 1.0;
      J(1, 3) = 1.0;
      J.block<1, 4>(0, 4) = fx() * x * theta_pow_over_r.transpose();
      J.block<1, 4>(1, 4) = fy() * y * theta_pow_over_r.transpose();
    }
    return {fx() * s * x + cx(), fy() * s * y + cy()};
  }

  /// Projection, or nullopt outside the valid domain (p_cam = 0 or θ ≥ θ_max).
  [[nodiscard]] std::optional<Vec2d> project_checked(const Vec3d& p_cam) const {
    if (!(p_cam.squaredNorm() > 0.0)) return std::nullopt;
    const double theta = std::atan2(p_cam.head<2>().norm(), p_cam.z());
    if (!(theta < theta_max_)) return std::nullopt;
    return project<double>(p_cam);
  }

  /// Unit-norm bearing of a pixel, or nullopt when its distorted angle θ_d lies beyond θ_d(θ_max).
  /// θ is found from θ_d by Newton's method safeguarded by bisection on [0, θ_max] (θ_d is monotone
  /// there), to full double precision. cv::fisheye::undistortPoints is not used: it iterates a fixed
  /// point (10 iterations to 1e-8 by default), cannot be templated, and returns z = 1 points, which
  /// cannot represent rays beyond 90°.
  [[nodiscard]] std::optional<Vec3d> unproject(const Vec2d& pixel) const {
    const Vec2d m_d((pixel.x() - cx()) / fx(), (pixel.y() - cy()) / fy());
    const double theta_d = m_d.norm();
    if (!std::isfinite(theta_d) || theta_d > theta_d_max_) return std::nullopt;
    if (theta_d < 1e-15) return Vec3d::UnitZ();
    double lo = 0.0, hi = theta_max_;
    double theta = std::min(theta_d, theta_max_);
    for (int it = 0; it < 60; ++it) {
      const double f = distort_angle(theta) - theta_d;
      if (std::abs(f) <= 1e-15 * (1.0 + theta_d)) break;
      (f < 0.0 ? lo : hi) = theta;
      const double dd = distort_angle_derivative(theta);
      double next = dd > 0.0 ? theta - f / dd : 0.5 * (lo + hi);
      if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
      theta = next;
    }
    if (!(std::abs(distort_angle(theta) - theta_d) <= 1e-10)) return std::nullopt;
    const Vec2d dir = std::sin(theta) * m_d / theta_d;
    return Vec3d(dir.x(), dir.y(), std::cos(theta));
  }

  /// Raw pixels → pixels of the ideal pinhole with the same K. Pixels whose ray has z ≤ 0 (θ ≥ 90°) or
  /// lies outside the valid domain come back as NaN.
  [[nodiscard]] std::vector<Vec2d> undistort_points(const std::vector<Vec2d>& pixels) const {
    std::vector<Vec2d> out;
    out.reserve(pixels.size());
    for (const Vec2d& px : pixels) {
      const auto b = unproject(px);
      if (b && b->z() > 1e-12) {
        out.emplace_back(fx() * b->x() / b->z() + cx(), fy() * b->y() / b->z() + cy());
      } else {
        out.push_back(detail::nan_pixel());
      }
    }
    return out;
  }

 private:
  static constexpr double kAxisRatio2 = 1e-24;  ///< (r / z)² below which the on-axis limit is used

  [[nodiscard]] double distort_angle(double theta) const {
    const double t2 = theta * theta;
    return theta * (1.0 + t2 * (k1() + t2 * (k2() + t2 * (k3() + t2 * k4()))));
  }
  [[nodiscard]] double distort_angle_derivative(double theta) const {
    const double t2 = theta * theta;
    return 1.0 + t2 * (3.0 * k1() + t2 * (5.0 * k2() + t2 * (7.0 * k3() + t2 * 9.0 * k4())));
  }

  int width_;
  int height_;
  Params params_;
  double theta_max_;    ///< largest ray angle of the valid domain
  double theta_d_max_;  ///< θ_d(θ_max)
};

static_assert(CameraModel<KannalaBrandt>);

FLOWSLAM_END_NAMESPACE

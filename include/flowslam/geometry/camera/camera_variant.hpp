// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry/camera: AnyCamera, a std::variant of the camera models for run-time configuration.
#pragma once

#include <optional>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/camera/concepts.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A camera whose model is chosen at run time (a settings file's Camera.type), without virtuals
/// (basalt's GenericCamera idea). The forwarding members dispatch with std::visit on every call; hot loops
/// should instead `visit` once and run monomorphic code on the concrete model:
///   `cam.visit([&](const auto& model) { return solve_pnp_ransac(p_world, pixels, model, config); });`
/// AnyCamera is not itself a CameraModel: its parameter count is a run-time value (num_params()).
class AnyCamera {
 public:
  using Variant = std::variant<PinholeRadtan, KannalaBrandt>;

  // Implicit on purpose: a concrete model converts to AnyCamera wherever one is expected.
  AnyCamera(const PinholeRadtan& camera) : camera_(camera) {}  // NOLINT(google-explicit-constructor)
  AnyCamera(const KannalaBrandt& camera) : camera_(camera) {}  // NOLINT(google-explicit-constructor)

  /// Calls f(model) with the concrete model and returns its result.
  template <typename F>
  decltype(auto) visit(F&& f) const {
    return std::visit(std::forward<F>(f), camera_);
  }
  [[nodiscard]] const Variant& variant() const { return camera_; }
  template <CameraModel C>
  [[nodiscard]] bool holds() const {
    return std::holds_alternative<C>(camera_);
  }
  /// The concrete model, or nullptr when another one is held.
  template <CameraModel C>
  [[nodiscard]] const C* get_if() const {
    return std::get_if<C>(&camera_);
  }

  [[nodiscard]] std::string_view name() const {
    return visit([](const auto& c) { return std::string_view(c.name()); });
  }
  [[nodiscard]] int num_params() const {
    return visit([](const auto& c) { return int(std::decay_t<decltype(c)>::kNumParams); });
  }
  [[nodiscard]] int width() const {
    return visit([](const auto& c) { return c.width(); });
  }
  [[nodiscard]] int height() const {
    return visit([](const auto& c) { return c.height(); });
  }
  [[nodiscard]] Mat3d K() const {
    return visit([](const auto& c) { return c.K(); });
  }
  [[nodiscard]] Eigen::VectorXd params() const {
    return visit([](const auto& c) { return Eigen::VectorXd(c.params()); });
  }
  [[nodiscard]] AnyCamera scaled(double sx, double sy) const {
    return visit([&](const auto& c) { return AnyCamera(c.scaled(sx, sy)); });
  }
  [[nodiscard]] AnyCamera resized(int new_width, int new_height) const {
    return visit([&](const auto& c) { return AnyCamera(c.resized(new_width, new_height)); });
  }

  template <typename T>
  [[nodiscard]] Vec2<T> project(const Vec3<T>& p_cam) const {
    return visit([&](const auto& c) { return c.template project<T>(p_cam); });
  }
  /// As CameraModel's Jacobian overload; J_pix_params, when given, is resized to 2 × num_params().
  Vec2d project(const Vec3d& p_cam, Mat<double, 2, 3>& J_pix_pcam, Eigen::MatrixXd* J_pix_params = nullptr) const {
    return visit([&](const auto& c) {
      constexpr int kN = std::decay_t<decltype(c)>::kNumParams;
      if (J_pix_params == nullptr) return c.project(p_cam, J_pix_pcam);
      Mat<double, 2, kN> J;
      const Vec2d pixel = c.project(p_cam, J_pix_pcam, &J);
      *J_pix_params = J;
      return pixel;
    });
  }
  [[nodiscard]] std::optional<Vec2d> project_checked(const Vec3d& p_cam) const {
    return visit([&](const auto& c) { return c.project_checked(p_cam); });
  }
  [[nodiscard]] std::optional<Vec3d> unproject(const Vec2d& pixel) const {
    return visit([&](const auto& c) { return c.unproject(pixel); });
  }
  [[nodiscard]] std::vector<Vec2d> undistort_points(const std::vector<Vec2d>& pixels) const {
    return visit([&](const auto& c) { return c.undistort_points(pixels); });
  }

 private:
  Variant camera_;
};

FLOWSLAM_END_NAMESPACE

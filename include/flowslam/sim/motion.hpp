// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: continuous camera motions along a path — smooth (TartanAir-easy-like), aggressive
// (TartanAir-hard-like) and racing (UZH-FPV-like, fast, low, banking, 45°-down camera).
#pragma once

#include <array>
#include <cmath>
#include <string_view>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/sim/path.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

enum class MotionProfile { smooth, aggressive, racing };

[[nodiscard]] inline std::string_view to_string(MotionProfile p) {
  switch (p) {
    case MotionProfile::smooth: return "smooth";
    case MotionProfile::aggressive: return "aggressive";
    case MotionProfile::racing: return "racing";
  }
  return "?";
}

/// Parameters of a camera motion. Angles in degrees, lengths in metres, times in seconds.
struct MotionParams {
  MotionProfile profile = MotionProfile::smooth;
  double speed = 1.0;            ///< mean speed along the path (m/s)
  double speed_variation = 0.2;  ///< relative speed modulation amplitude (< 0.9)
  double speed_freq_hz = 0.1;    ///< typical frequency of the speed modulation
  double height = 1.4;           ///< camera height above the floor (m)
  double height_amp = 0.1;       ///< vertical wander amplitude (m)
  double lateral_amp = 0.3;      ///< sideways wander amplitude (m)
  double wander_freq_hz = 0.08;  ///< typical frequency of the positional wander
  double pitch_deg = 0.0;        ///< base pitch, positive = looking down (45 for the racing rig)
  double yaw_amp_deg = 5.0;      ///< rotation wander amplitudes
  double pitch_amp_deg = 3.0;
  double roll_amp_deg = 2.0;
  double rot_freq_hz = 0.1;      ///< typical frequency of the rotation wander
  double bank_gain = 0.0;        ///< racing: roll = bank_gain · atan(v² κ / g)
  double heading_window = 1.0;   ///< path-tangent smoothing window (m)
  double start_s = 0.0;          ///< arc length at t = 0
  bool reverse = false;          ///< travel the path clockwise
};

/// A band-limited random signal: the sum of three sinusoids with random frequencies in
/// [0.5, 1.6]·f and phases, with amplitudes summing to `amp` (so |x(t)| ≤ amp).
class Wander {
 public:
  Wander() = default;
  Wander(double amp, double freq_hz, Rng& rng) {
    double wsum = 0.0;
    for (int k = 0; k < 3; ++k) {
      w_[static_cast<std::size_t>(k)] = rng.uniform(0.5, 1.0);
      wsum += w_[static_cast<std::size_t>(k)];
    }
    for (int k = 0; k < 3; ++k) {
      auto i = static_cast<std::size_t>(k);
      a_[i] = amp * w_[i] / wsum;
      om_[i] = 6.283185307179586 * freq_hz * rng.uniform(0.5, 1.6) * (1.0 + 0.5 * k);
      ph_[i] = rng.uniform(0.0, 6.283185307179586);
    }
  }
  [[nodiscard]] double operator()(double t) const {
    double x = 0.0;
    for (std::size_t k = 0; k < 3; ++k) x += a_[k] * std::sin(om_[k] * t + ph_[k]);
    return x;
  }
  /// ∫₀ᵗ x(τ) dτ.
  [[nodiscard]] double integral(double t) const {
    double x = 0.0;
    for (std::size_t k = 0; k < 3; ++k)
      if (om_[k] > 0) x += a_[k] / om_[k] * (std::cos(ph_[k]) - std::cos(om_[k] * t + ph_[k]));
    return x;
  }

 private:
  std::array<double, 3> a_{}, om_{}, ph_{}, w_{};
};

/// Camera trajectory T_scene_cam(t) (scene frame z up; camera optical axes) following a Path.
class CameraMotion {
 public:
  CameraMotion() = default;
  CameraMotion(const Path& path, const MotionParams& p, std::uint64_t seed) : path_(&path), p_(p) {
    Rng rng(hash_coords(seed, 0x6D6F74696F6EULL));
    speed_ = Wander(p.speed_variation, p.speed_freq_hz, rng);
    lateral_ = Wander(p.lateral_amp, p.wander_freq_hz, rng);
    vertical_ = Wander(p.height_amp, p.wander_freq_hz * 1.3, rng);
    yaw_ = Wander(p.yaw_amp_deg * kDeg, p.rot_freq_hz, rng);
    pitch_ = Wander(p.pitch_amp_deg * kDeg, p.rot_freq_hz * 1.2, rng);
    roll_ = Wander(p.roll_amp_deg * kDeg, p.rot_freq_hz * 0.9, rng);
  }

  [[nodiscard]] const MotionParams& params() const noexcept { return p_; }

  /// Arc length travelled at time t.
  [[nodiscard]] double arc_length(double t) const {
    const double d = p_.speed * (t + speed_.integral(t));
    return p_.start_s + (p_.reverse ? -d : d);
  }

  /// T_scene_cam at time t (s).
  [[nodiscard]] SE3d pose(double t) const {
    const double s = arc_length(t);
    const double dir = p_.reverse ? -1.0 : 1.0;
    const Vec2d tan = dir * path_->tangent(s, p_.heading_window);
    const Vec2d nor(-tan.y(), tan.x());
    const Vec2d xy = path_->point(s) + lateral_(t) * nor;
    const Vec3d position(xy.x(), xy.y(), p_.height + vertical_(t));
    const double yaw = std::atan2(tan.y(), tan.x()) + yaw_(t);
    const double pitch = p_.pitch_deg * kDeg + pitch_(t);
    double roll = roll_(t);
    if (p_.bank_gain != 0.0) {
      const double v = p_.speed * (1.0 + speed_(t));
      const double kappa = dir * path_->curvature(s, 2.0 * p_.heading_window);
      roll += p_.bank_gain * std::atan(v * v * kappa / 9.81);
    }
    // Body frame (x forward, y left, z up) = Rz(yaw) Ry(pitch) Rx(roll); positive pitch looks down.
    const Mat3d R_scene_body = (Eigen::AngleAxisd(yaw, Vec3d::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3d::UnitY()) *
                                Eigen::AngleAxisd(-roll, Vec3d::UnitX()))
                                   .toRotationMatrix();
    return SE3d(Mat3d(R_scene_body * R_body_optical()), position);
  }

  /// Optical axes in the body frame: x_opt = −y_body (right), y_opt = −z_body (down), z_opt = x_body.
  [[nodiscard]] static Mat3d R_body_optical() {
    Mat3d M;
    M << 0, 0, 1,  //
        -1, 0, 0,  //
        0, -1, 0;
    return M;
  }

 private:
  static constexpr double kDeg = 3.141592653589793 / 180.0;
  const Path* path_ = nullptr;
  MotionParams p_;
  Wander speed_, lateral_, vertical_, yaw_, pitch_, roll_;
};

}  // namespace sim
FLOWSLAM_END_NAMESPACE

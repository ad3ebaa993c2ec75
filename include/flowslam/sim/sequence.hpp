// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: a synthetic sequence = scene + motion + conditions, rendered frame by frame with its
// ground truth (pose, z-depth, flow between any two frames).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>

#include <opencv2/core.hpp>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/sim/ground_truth.hpp"
#include "flowslam/sim/motion.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/sim/renderer.hpp"
#include "flowslam/sim/scenes.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// The photometric and timing failure modes, each a parameter (defaults: none of them).
struct Conditions {
  double exposure_gain = 1.0;           ///< global brightness; < 1 is darkness (0.12 ≈ near darkness)
  double read_noise = 0.0;              ///< Gaussian read noise σ in gray levels (0–255)
  double shot_noise = 0.0;              ///< photon noise: σ = shot_noise · √(signal in gray levels)
  int illumination_change_frame = -1;   ///< nominal frame index from which lighting state 1 holds; −1 none
  double blur_exposure_s = 0.0;         ///< exposure time for motion blur; 0 = none
  int blur_subframes = 1;               ///< sub-frames integrated over the exposure (cost scales with it)
  int drop_start = -1;                  ///< first nominal frame of a dropped-frame gap; −1 none
  int drop_count = 0;                   ///< length of the gap (frames never delivered)
};

/// Everything that defines a sequence; with the seed it determines the output bit for bit.
struct SequenceSpec {
  std::string name;
  std::string suite;
  std::string description;
  std::uint64_t seed = 0;
  int frames = 300;         ///< delivered frames (the scene is sized for `nominal_frames`)
  int nominal_frames = 300;
  double fps = 10.0;
  CameraIntrinsics camera;
  SceneParams scene;
  MotionParams motion;
  Conditions conditions;
  bool revisit = false;     ///< the path returns to its start and re-observes it
};

/// One rendered frame: 8-bit gray image, z-depth (m, CV_32F), body ids (CV_8U, see RenderOutput),
/// T_world_cam and the time stamp.
struct SimFrame {
  cv::Mat image;
  cv::Mat depth;
  cv::Mat object;
  SE3d T_world_cam;
  double time_s = 0.0;
};

/// Renders a SequenceSpec. World frame of the poses: x = scene x, y = down (gravity), z = scene y —
/// an "optical-like" world, so that its TartanAir NED counterpart has z down as real TartanAir.
class SequenceGenerator {
 public:
  explicit SequenceGenerator(SequenceSpec spec)
      : spec_(std::move(spec)),
        built_(std::make_unique<BuiltScene>(build_scene(spec_.scene, spec_.seed))),
        motion_(built_->path, spec_.motion, spec_.seed),
        renderer_(built_->scene, spec_.camera) {}

  SequenceGenerator(const SequenceGenerator&) = delete;
  SequenceGenerator& operator=(const SequenceGenerator&) = delete;

  [[nodiscard]] const SequenceSpec& spec() const noexcept { return spec_; }
  [[nodiscard]] const BuiltScene& scene() const noexcept { return *built_; }
  [[nodiscard]] const CameraMotion& motion() const noexcept { return motion_; }
  [[nodiscard]] int size() const noexcept { return spec_.frames; }

  /// Nominal frame index of delivered frame i (skips the dropped-frame gap).
  [[nodiscard]] int nominal_index(int i) const noexcept {
    const auto& c = spec_.conditions;
    return (c.drop_start >= 0 && i >= c.drop_start) ? i + c.drop_count : i;
  }
  /// Time of delivered frame i (s), mid-exposure.
  [[nodiscard]] double time(int i) const noexcept { return nominal_index(i) / spec_.fps; }
  [[nodiscard]] TimestampNs stamp_ns(int i) const noexcept {
    return static_cast<TimestampNs>(std::llround(time(i) * 1e9));
  }

  /// R_world_scene: world x = scene x, world y = −scene z (down), world z = scene y.
  [[nodiscard]] static SE3d T_world_scene() {
    Mat3d R;
    R << 1, 0, 0,  //
        0, 0, -1,  //
        0, 1, 0;
    return SE3d(R, Vec3d::Zero());
  }

  /// Ground-truth pose T_world_cam of delivered frame i.
  [[nodiscard]] SE3d pose(int i) const { return T_world_scene() * motion_.pose(time(i)); }

  /// Lighting state at delivered frame i.
  [[nodiscard]] int light_state(int i) const noexcept {
    const int c = spec_.conditions.illumination_change_frame;
    return (c >= 0 && nominal_index(i) >= c) ? 1 : 0;
  }

  /// Renders delivered frame i with all conditions (blur, lighting, darkness, noise).
  [[nodiscard]] SimFrame render(int i) {
    SimFrame f;
    f.time_s = time(i);
    f.T_world_cam = pose(i);
    const auto& c = spec_.conditions;
    const int ls = light_state(i);
    const int n_sub = c.blur_exposure_s > 0.0 ? std::max(1, c.blur_subframes) : 1;
    // Geometry (and, without blur, the image) at mid-exposure; with blur the image integrates n_sub
    // sub-frames spread over the exposure, so the cost is (n_sub + geometry-only pass).
    renderer_.render(motion_.pose(f.time_s), f.time_s, ls, out_, n_sub == 1);
    f.depth = out_.depth.clone();
    f.object = out_.object.clone();
    if (n_sub == 1) {
      out_.radiance.copyTo(acc_);
    } else {
      acc_.create(spec_.camera.height, spec_.camera.width, CV_32F);
      acc_.setTo(0.0f);
      for (int k = 0; k < n_sub; ++k) {
        const double ts = f.time_s + c.blur_exposure_s * ((k + 0.5) / n_sub - 0.5);
        renderer_.render(motion_.pose(ts), ts, ls, out_, true);
        acc_ += out_.radiance;
      }
      acc_ *= 1.0 / n_sub;
    }
    f.image = expose(acc_, i);
    return f;
  }

  /// Depth and body ids only (no shading) of delivered frame i, at its mid-exposure time.
  void render_geometry(int i, cv::Mat& depth, cv::Mat& object) {
    renderer_.render(motion_.pose(time(i)), time(i), light_state(i), out_, false);
    out_.depth.copyTo(depth);
    out_.object.copyTo(object);
  }

  /// Ground-truth flow between delivered frames i and j (any two).
  [[nodiscard]] FlowGt flow(int i, int j, const FlowGtOptions& opt = {}) {
    cv::Mat di, oi, dj, oj;
    render_geometry(i, di, oi);
    render_geometry(j, dj, oj);
    return compute_flow(spec_.camera, di, oi, pose(i), pose(j), dj, oj, opt);
  }

  /// Ground-truth flow between two frames already rendered.
  [[nodiscard]] FlowGt flow(const SimFrame& fi, const SimFrame& fj, const FlowGtOptions& opt = {}) const {
    return compute_flow(spec_.camera, fi.depth, fi.object, fi.T_world_cam, fj.T_world_cam, fj.depth, fj.object, opt);
  }

  /// Radiance → 8-bit: gain, photon + read noise (counter-based, per pixel, thread-independent), round.
  [[nodiscard]] cv::Mat expose(const cv::Mat& radiance, int frame) const {
    const auto& c = spec_.conditions;
    cv::Mat img(radiance.size(), CV_8U);
    const float gain = static_cast<float>(255.0 * c.exposure_gain);
    const float read = static_cast<float>(c.read_noise), shot = static_cast<float>(c.shot_noise);
    const std::uint64_t fseed = hash_coords(spec_.seed, 0x6E6F697365ULL, static_cast<std::uint64_t>(nominal_index(frame)));
    cv::parallel_for_(cv::Range(0, radiance.rows), [&](const cv::Range& rows) {
      for (int r = rows.start; r < rows.end; ++r) {
        const float* in = radiance.ptr<float>(r);
        std::uint8_t* o = img.ptr<std::uint8_t>(r);
        for (int col = 0; col < radiance.cols; ++col) {
          float x = in[col] * gain;
          if (read > 0.0f || shot > 0.0f) {
            const std::uint64_t h = hash_coords(fseed, static_cast<std::uint64_t>(r), static_cast<std::uint64_t>(col));
            const float u1 = 1.0f - hash_unit_float(h), u2 = hash_unit_float(mix64(h));
            const float g = std::sqrt(-2.0f * std::log(u1)) * std::cos(6.2831853f * u2);
            x += g * std::sqrt(read * read + shot * shot * std::max(0.0f, x));
          }
          o[col] = static_cast<std::uint8_t>(std::clamp(std::lround(x), 0L, 255L));
        }
      }
    });
    return img;
  }

 private:
  SequenceSpec spec_;
  std::unique_ptr<BuiltScene> built_;
  CameraMotion motion_;
  Renderer renderer_;
  RenderOutput out_;
  cv::Mat acc_;
};

}  // namespace sim
FLOWSLAM_END_NAMESPACE

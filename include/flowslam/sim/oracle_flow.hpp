// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: the exact flow of a synthetic sequence as a FlowEstimator (an oracle for ablations).
#pragma once

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/flow/flow_estimator.hpp"
#include "flowslam/flow/flow_field.hpp"
#include "flowslam/sim/ground_truth.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// The spec of a suite sequence rendered into `dir` (flowslam_render, flowslam_study's cache): its sequence.yaml
/// names the sequence (`Sim.name`) and holds its seed, frame count, camera and texture size, as write_sequence writes
/// them; every other field is the suite's. nullopt when `dir` has no sequence.yaml or the file has no `Sim.name` (a
/// real dataset); an Error when it names a sequence no suite has.
[[nodiscard]] inline std::optional<SequenceSpec> read_sequence_spec(const std::filesystem::path& dir) {
  const std::filesystem::path yaml = dir / "sequence.yaml";
  std::error_code ec;
  if (!std::filesystem::is_regular_file(yaml, ec)) return std::nullopt;
  cv::FileStorage fs(yaml.string(), cv::FileStorage::READ);
  if (!fs.isOpened() || fs["Sim.name"].empty()) return std::nullopt;
  SequenceSpec spec = sequence_spec(static_cast<std::string>(fs["Sim.name"]),
                                    std::stoull(static_cast<std::string>(fs["Sim.seed"])));
  spec.frames = static_cast<int>(fs["Sim.frames"]);
  // The camera and texture size as written (a rendering may differ from the suite's defaults in these).
  spec.camera.fx = static_cast<double>(fs["Camera1.fx"]);
  spec.camera.fy = static_cast<double>(fs["Camera1.fy"]);
  spec.camera.cx = static_cast<double>(fs["Camera1.cx"]);
  spec.camera.cy = static_cast<double>(fs["Camera1.cy"]);
  spec.camera.width = static_cast<int>(fs["Camera.width"]);
  spec.camera.height = static_cast<int>(fs["Camera.height"]);
  spec.scene.texture_size = static_cast<int>(fs["Sim.scene.textureSize"]);
  return spec;
}

/// Settings of OracleFlow.
struct OracleFlowOptions {
  /// Every `check_every`-th frame (and the first) is rendered in full and compared with the image given to
  /// `prepare`: a mean absolute difference above `max_mean_abs_diff` gray levels means the frames are out of step
  /// with the sequence (a skipped, repeated or foreign frame), an Error. 0: never check.
  int check_every = 50;
  double max_mean_abs_diff = 0.5;
  /// The value written into the flow where it is undefined (occluded, out of view, a moving body): so far off that
  /// the nearest-keypoint rule finds nothing there, i.e. the point is not visible.
  float invalid_flow = 1e4f;
};

/// The exact optical flow of a synthetic sequence (compute_flow on the generator's depth, body ids and poses), as a
/// FlowEstimator: what the flow presets reach with a perfect network, which separates the network's error from what
/// the association itself (FAST re-detection, the 2-px rule, the thresholds) allows. Not a method: it reads the
/// simulator.
///
/// **Contract.** `prepare` must be called once per frame of the sequence, in order, from frame 0 (FlowAssociation
/// does exactly that in `extract`): the k-th call stands for frame k, whose geometry is rendered again from the
/// spec (random access, no shading). Every `check_every`-th frame is also shaded and compared with the given image,
/// so frames out of step are an Error and not a silently wrong flow. The flow is defined where compute_flow marks a
/// pixel valid, with confidence 1 on both axes; elsewhere confidence 0 and the flow `invalid_flow`, so that no
/// keypoint is found there.
class OracleFlow {
 public:
  /// One frame's geometry (shared, immutable).
  struct FrameFeatures {
    std::shared_ptr<const SimFrame> frame;
  };

  explicit OracleFlow(SequenceSpec spec, const OracleFlowOptions& opt = {})
      : generator_(std::make_unique<SequenceGenerator>(std::move(spec))), opt_(opt) {}

  [[nodiscard]] FrameFeatures prepare(const GrayImageView& gray) {
    if (gray.empty()) throw Error("OracleFlow::prepare: empty image");
    const SequenceSpec& spec = generator_->spec();
    if (next_ >= spec.frames) {
      throw Error("OracleFlow::prepare: frame " + std::to_string(next_) + " is past the end of '" + spec.name +
                  "' (" + std::to_string(spec.frames) + " frames)");
    }
    if (gray.width != spec.camera.width || gray.height != spec.camera.height) {
      throw Error("OracleFlow::prepare: the image is " + std::to_string(gray.width) + "x" + std::to_string(gray.height) +
                  ", '" + spec.name + "' renders " + std::to_string(spec.camera.width) + "x" +
                  std::to_string(spec.camera.height));
    }
    const int i = next_++;
    auto f = std::make_shared<SimFrame>();
    if (opt_.check_every > 0 && i % opt_.check_every == 0) {
      *f = generator_->render(i);
      const cv::Mat given(gray.height, gray.width, CV_8U, const_cast<std::uint8_t*>(gray.data),
                          static_cast<std::size_t>(gray.stride));
      const double diff = cv::norm(given, f->image, cv::NORM_L1) / static_cast<double>(given.total());
      if (diff > opt_.max_mean_abs_diff) {
        throw Error("OracleFlow::prepare: call " + std::to_string(i) + " does not show frame " + std::to_string(i) +
                    " of '" + spec.name + "' (mean |difference| " + std::to_string(diff) +
                    " gray levels): prepare must see every frame once, in order");
      }
      f->image.release();
    } else {
      generator_->render_geometry(i, f->depth, f->object);
      f->T_world_cam = generator_->pose(i);
    }
    return {std::move(f)};
  }

  [[nodiscard]] FlowField estimate(const FrameFeatures& from, const FrameFeatures& to) {
    FlowField out;
    estimate(from, to, out);
    return out;
  }

  void estimate(const FrameFeatures& from, const FrameFeatures& to, FlowField& out) const {
    if (!from.frame || !to.frame) throw Error("OracleFlow::estimate: unprepared frame");
    const SimFrame& a = *from.frame;
    const SimFrame& b = *to.frame;
    const FlowGt gt = compute_flow(generator_->spec().camera, a.depth, a.object, a.T_world_cam, b.T_world_cam,
                                   b.depth, b.object);
    const int W = gt.flow.cols, H = gt.flow.rows;
    out.resize(W, H);
    out.iterations = 0;
    const std::size_t plane = out.plane();
    for (int y = 0; y < H; ++y) {
      const auto* f = gt.flow.ptr<cv::Vec2f>(y);
      const std::uint8_t* m = gt.mask.ptr<std::uint8_t>(y);
      for (int x = 0; x < W; ++x) {
        const std::size_t k = static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x);
        const bool valid = m[x] != 0;
        out.flow[k] = valid ? f[x][0] : opt_.invalid_flow;
        out.flow[plane + k] = valid ? f[x][1] : opt_.invalid_flow;
        out.confidence[k] = out.confidence[plane + k] = valid ? 1.0f : 0.0f;
      }
    }
  }

  [[nodiscard]] const SequenceSpec& spec() const noexcept { return generator_->spec(); }
  /// Frames prepared so far.
  [[nodiscard]] int frames_prepared() const noexcept { return next_; }

 private:
  std::unique_ptr<SequenceGenerator> generator_;
  OracleFlowOptions opt_;
  int next_ = 0;
};

static_assert(FlowEstimator<OracleFlow>);

}  // namespace sim
FLOWSLAM_END_NAMESPACE

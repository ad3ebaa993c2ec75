// SPDX-License-Identifier: BSD-3-Clause
// flowslam/flow: OpenCV's DIS optical flow (Kroeger et al., ECCV 2016) as the classical FlowEstimator peer.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/video.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/flow/flow_estimator.hpp"
#include "flowslam/flow/flow_field.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Settings of DisFlow.
struct DisFlowOptions {
  int preset = cv::DISOpticalFlow::PRESET_MEDIUM;  ///< PRESET_ULTRAFAST, PRESET_FAST or PRESET_MEDIUM (OpenCV defaults)
  /// false: confidence 1 everywhere (DIS has no confidence of its own). true: also run DIS to → from and set
  /// c_axis = exp(−|e_axis| / b0) with e = f_fwd(p) + f_bwd(p + f_fwd(p)) the forward-backward inconsistency and
  /// b0 = kConfidenceB0 = 1.661 px, FlowGRUNet's (so c > 0.3 ⟺ |e_axis| < 2 px); costs a second DIS call.
  bool forward_backward_confidence = false;
};

/// Dense inverse search optical flow (Kroeger, Timofte, Dai, Van Gool, "Fast Optical Flow using Dense Inverse
/// Search", ECCV 2016), i.e. OpenCV's `cv::DISOpticalFlow` with one of its presets (PRESET_MEDIUM by default, the
/// baseline of the hospital benchmark), wrapped as a FlowEstimator. FrameFeatures is the frame itself (DIS builds
/// its pyramids per call, so there is nothing to cache). Confidence: 1 everywhere unless
/// `forward_backward_confidence` (see DisFlowOptions). Uses OpenCV's own threading setting (cv::setNumThreads).
class DisFlow {
 public:
  /// An 8-bit gray frame (a deep copy, so the caller's buffer may be reused).
  struct FrameFeatures {
    cv::Mat gray;
  };

  explicit DisFlow(DisFlowOptions options = {}) : options_(options), dis_(cv::DISOpticalFlow::create(options.preset)) {}

  [[nodiscard]] const DisFlowOptions& options() const noexcept { return options_; }

  [[nodiscard]] FrameFeatures prepare(const GrayImageView& gray) const {
    if (gray.empty()) throw Error("DisFlow::prepare: empty image");
    const cv::Mat view(gray.height, gray.width, CV_8UC1, const_cast<std::uint8_t*>(gray.data), static_cast<std::size_t>(gray.stride));
    return {view.clone()};
  }
  /// The same from a cv::Mat (CV_8UC1).
  [[nodiscard]] FrameFeatures prepare(const cv::Mat& gray) const {
    if (gray.type() != CV_8UC1) throw Error("DisFlow::prepare: expected an 8-bit 1-channel image");
    return {gray.clone()};
  }

  [[nodiscard]] FlowField estimate(const FrameFeatures& from, const FrameFeatures& to) {
    FlowField f;
    estimate(from, to, f);
    return f;
  }
  void estimate(const FrameFeatures& from, const FrameFeatures& to, FlowField& out) {
    if (from.gray.size() != to.gray.size() || from.gray.empty())
      throw Error("DisFlow::estimate: frames of different sizes (or empty)");
    fwd_.release();  // see fwd_: no warm start from the previous pair
    dis_->calc(from.gray, to.gray, fwd_);
    copy_planar(fwd_, out);
    if (!options_.forward_backward_confidence) {
      std::fill(out.confidence.begin(), out.confidence.end(), 1.0f);
      return;
    }
    bwd_.release();
    dis_->calc(to.gray, from.gray, bwd_);
    copy_planar(bwd_, backward_);
    const std::size_t plane = out.plane();
    for (int y = 0; y < out.height; ++y)
      for (int x = 0; x < out.width; ++x) {
        const Vec2f f = out.flow_at(x, y);
        const Vec2f e = f + backward_.flow_at(Vec2f(static_cast<float>(x), static_cast<float>(y)) + f);
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(out.width) + static_cast<std::size_t>(x);
        out.confidence[i] = confidence_of_error(e.x());
        out.confidence[plane + i] = confidence_of_error(e.y());
      }
  }

 private:
  /// DIS's interleaved CV_32FC2 flow into `out`'s planar maps (confidence untouched, iterations 0).
  static void copy_planar(const cv::Mat& flow, FlowField& out) {
    out.resize(flow.cols, flow.rows);
    out.iterations = 0;
    const std::size_t plane = out.plane();
    for (int y = 0; y < flow.rows; ++y) {
      const auto* row = flow.ptr<cv::Vec2f>(y);
      for (int x = 0; x < flow.cols; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(flow.cols) + static_cast<std::size_t>(x);
        out.flow[i] = row[x][0];
        out.flow[plane + i] = row[x][1];
      }
    }
  }

  DisFlowOptions options_;
  cv::Ptr<cv::DISOpticalFlow> dis_;
  // DIS's outputs, released before each call: cv::DISOpticalFlow::calc starts from the flow it is handed when that has
  // the frame's size, so a kept buffer would warm-start every pair from the previous pair's flow (which made the
  // hospital DIS-medium baseline 13.4 / 25.5 / 47.6 / 84.2 px instead of OpenCV's own 14.5 / 29.9 / 60.7 / 109.2).
  cv::Mat fwd_, bwd_;
  FlowField backward_;  ///< scratch: bwd_ planar, sampled at p + f(p)
};

static_assert(FlowEstimator<DisFlow>);

FLOWSLAM_END_NAMESPACE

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
  /// b0 = FlowGRUNet's 1.661 px (so c > 0.3 ⟺ |e_axis| < 2 px); costs a second DIS call.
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
    dis_->calc(from.gray, to.gray, fwd_);
    const int w = from.gray.cols;
    const int h = from.gray.rows;
    out.resize(w, h);
    out.iterations = 0;
    const std::size_t plane = out.plane();
    for (int y = 0; y < h; ++y) {
      const auto* row = fwd_.ptr<cv::Vec2f>(y);
      for (int x = 0; x < w; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
        out.flow[i] = row[x][0];
        out.flow[plane + i] = row[x][1];
      }
    }
    if (!options_.forward_backward_confidence) {
      std::fill(out.confidence.begin(), out.confidence.end(), 1.0f);
      return;
    }
    dis_->calc(to.gray, from.gray, bwd_);
    const float b0 = static_cast<float>(2.0 / std::log(1.0 / 0.3));
    for (int y = 0; y < h; ++y) {
      const auto* row = fwd_.ptr<cv::Vec2f>(y);
      for (int x = 0; x < w; ++x) {
        const float px = std::clamp(static_cast<float>(x) + row[x][0], 0.0f, static_cast<float>(w - 1));
        const float py = std::clamp(static_cast<float>(y) + row[x][1], 0.0f, static_cast<float>(h - 1));
        const int x0 = std::min(static_cast<int>(px), w - 2 < 0 ? 0 : w - 2);
        const int y0 = std::min(static_cast<int>(py), h - 2 < 0 ? 0 : h - 2);
        const float ax = px - static_cast<float>(x0);
        const float ay = py - static_cast<float>(y0);
        const int x1 = std::min(x0 + 1, w - 1);
        const int y1 = std::min(y0 + 1, h - 1);
        const cv::Vec2f b = (1.0f - ay) * ((1.0f - ax) * bwd_.at<cv::Vec2f>(y0, x0) + ax * bwd_.at<cv::Vec2f>(y0, x1)) +
                            ay * ((1.0f - ax) * bwd_.at<cv::Vec2f>(y1, x0) + ax * bwd_.at<cv::Vec2f>(y1, x1));
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
        out.confidence[i] = std::exp(-std::abs(row[x][0] + b[0]) / b0);
        out.confidence[plane + i] = std::exp(-std::abs(row[x][1] + b[1]) / b0);
      }
    }
  }

 private:
  DisFlowOptions options_;
  cv::Ptr<cv::DISOpticalFlow> dis_;
  cv::Mat fwd_, bwd_;
};

static_assert(FlowEstimator<DisFlow>);

FLOWSLAM_END_NAMESPACE

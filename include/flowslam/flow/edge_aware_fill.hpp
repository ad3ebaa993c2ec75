// SPDX-License-Identifier: BSD-3-Clause
// flowslam/flow: a flow estimator's forward-backward-consistent pixels, and EpicFlow's edge-aware interpolation of
// them where it is not consistent (the textureless walls a network cannot see moving).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/ximgproc/sparse_match_interpolator.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/flow/flow_estimator.hpp"
#include "flowslam/flow/flow_field.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Settings of EdgeAwareFill. The constants come from the literature (Sundaram et al., OpenCV's defaults), the fine
/// network's grid and FlowGRUNet's confidence; none was fitted to an evaluation set.
struct EdgeAwareFillOptions {
  /// Which of the estimator's pixels are kept (and seed the interpolation): those that pass the forward-backward
  /// test below (a second, backward, estimate per pair), or those the estimator itself is confident of.
  enum class Keep { forward_backward, confidence };
  Keep keep = Keep::forward_backward;
  /// Keep::confidence: kept where c_x·c_y ≥ this; 0.3² is FlowGRUNet's c_axis > 0.3 ⟺ its Laplace scale (the
  /// expected axis error) below 2 px, on both axes.
  float min_confidence = 0.09f;
  /// A pixel p is consistent when its forward-backward error e = f(p) + b(p + f(p)) satisfies
  /// ‖e‖² < consistency_relative · (‖f(p)‖² + ‖b(p + f(p))‖²) + consistency_px2: the occlusion test of Sundaram, Brox,
  /// Keutzer ("Dense point trajectories by GPU-accelerated large displacement optical flow", ECCV 2010; 0.01 and
  /// 0.5 px², also UnFlow's), which tolerates more where the motion is larger.
  float consistency_relative = 0.01f;
  float consistency_px2 = 0.5f;
  /// Seeds for the interpolation: the consistent pixels on a regular lattice of this step (px): one per cell of the
  /// fine network's 8-px grid, ~4800 at 640×480 (EpicFlow interpolates DeepMatching's ~5000 matches).
  int seed_step = 8;
  /// Below this many seeds the pair's flow is left as the estimator gave it (nothing to interpolate from).
  int min_seeds = 16;
};

/// The flow of `Net` kept where it is forward-backward consistent, and elsewhere the edge-aware interpolation of the
/// consistent pixels (Revaud, Weinzaepfel, Harchaoui, Schmid, "EpicFlow", CVPR 2015: locally-weighted affine fits
/// over the seeds nearest in geodesic distance along the source frame's edges; OpenCV's
/// `cv::ximgproc::EdgeAwareInterpolator` with its defaults, K = 128 neighbours, σ = 0.05, RANSAC and the
/// fast-global-smoother post-processing). A network's flow on a large textureless surface of a real image is often a
/// guess that does not survive the backward pass; the surface's true flow is then the smooth continuation of the flow
/// along its textured borders, which is what the interpolation computes. Where the estimator is right but its backward
/// flow is not (our renders at large displacements), the fill makes the flow worse: docs/flow.md has both.
///
/// Confidence: per axis c_net · confidence_of_error(e_axis) = c_net · exp(−|e_axis| / b0) (b0 = 1.661 px, so the
/// factor is above 0.3 exactly where the axis' inconsistency is below 2 px), with e the forward-backward inconsistency
/// of the network's flow, so that the interpolated pixels (inconsistent by construction) rank below the kept ones.
/// Costs a second, backward, estimate per pair (the frames' features are reused) and the interpolation (35–50 ms of CPU at 640×480).
///
/// **Contract.** As `Net`'s; FrameFeatures also keep the 8-bit frame (the interpolation's edges). One thread at a
/// time (OpenCV's own threading setting applies to the interpolator, which allocates on every call).
template <FlowEstimator Net>
class EdgeAwareFill {
 public:
  struct FrameFeatures {
    typename Net::FrameFeatures net;
    cv::Mat gray;
  };

  explicit EdgeAwareFill(std::shared_ptr<Net> net, EdgeAwareFillOptions options = {})
      : net_(std::move(net)), options_(options), epic_(cv::ximgproc::createEdgeAwareInterpolator()) {
    if (!net_) throw Error("EdgeAwareFill: no estimator");
    if (options_.seed_step < 1 || options_.consistency_relative < 0.0f || options_.consistency_px2 <= 0.0f)
      throw Error("EdgeAwareFill: seed_step and consistency_px2 must be positive, consistency_relative ≥ 0");
  }

  [[nodiscard]] Net& estimator() noexcept { return *net_; }
  [[nodiscard]] const EdgeAwareFillOptions& options() const noexcept { return options_; }
  /// Pixels of the last pair whose flow is the interpolation's (0 when the pair was left as the estimator gave it).
  [[nodiscard]] std::size_t filled_pixels() const noexcept { return filled_; }
  /// Seeds the last pair's interpolation used.
  [[nodiscard]] std::size_t seeds() const noexcept { return from_.size(); }

  [[nodiscard]] FrameFeatures prepare(const GrayImageView& gray) {
    if (gray.empty()) throw Error("EdgeAwareFill::prepare: empty image");
    const cv::Mat view(gray.height, gray.width, CV_8UC1, const_cast<std::uint8_t*>(gray.data),
                       static_cast<std::size_t>(gray.stride));
    return {net_->prepare(gray), view.clone()};
  }

  [[nodiscard]] FlowField estimate(const FrameFeatures& from, const FrameFeatures& to) {
    FlowField out;
    estimate(from, to, out);
    return out;
  }

  void estimate(const FrameFeatures& from, const FrameFeatures& to, FlowField& out) {
    net_->estimate(from.net, to.net, out);
    complete(from.net, to.net, from.gray, to.gray, out);
  }

  /// The second half of `estimate`, for a caller that has already run the estimator forward into `out` (the frames'
  /// estimator features and their 8-bit images, CV_8UC1): runs it backward, keeps the consistent pixels, fills the
  /// rest.
  void complete(const typename Net::FrameFeatures& from_net, const typename Net::FrameFeatures& to_net,
                const cv::Mat& from_gray, const cv::Mat& to_gray, FlowField& out) {
    const bool fb = options_.keep == EdgeAwareFillOptions::Keep::forward_backward;
    if (fb) net_->estimate(to_net, from_net, backward_);
    if ((fb && (backward_.width != out.width || backward_.height != out.height)) || from_gray.cols != out.width ||
        from_gray.rows != out.height || to_gray.size() != from_gray.size() || from_gray.type() != CV_8UC1)
      throw Error("EdgeAwareFill: the flows and the frame differ in size");
    const int w = out.width, h = out.height;
    const std::size_t plane = out.plane();
    consistent_.assign(plane, 0);
    from_.clear();
    to_.clear();
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
        const Vec2f f(out.flow[i], out.flow[plane + i]);
        const Vec2f q = Vec2f(static_cast<float>(x), static_cast<float>(y)) + f;
        const bool inside = q.x() >= 0.0f && q.y() >= 0.0f && q.x() <= static_cast<float>(w - 1) &&
                            q.y() <= static_cast<float>(h - 1);
        if (!fb) {
          if (!inside || out.confidence[i] * out.confidence[plane + i] < options_.min_confidence) continue;
        } else {
          const Vec2f b = backward_.flow_at(q);
          const Vec2f e = f + b;
          out.confidence[i] *= confidence_of_error(e.x());
          out.confidence[plane + i] *= confidence_of_error(e.y());
          if (!inside || e.squaredNorm() >= options_.consistency_relative * (f.squaredNorm() + b.squaredNorm()) +
                                                options_.consistency_px2)
            continue;
        }
        consistent_[i] = 1;
        if (x % options_.seed_step == options_.seed_step / 2 && y % options_.seed_step == options_.seed_step / 2) {
          from_.emplace_back(static_cast<float>(x), static_cast<float>(y));
          to_.emplace_back(q.x(), q.y());
        }
      }
    filled_ = 0;
    if (static_cast<int>(from_.size()) < options_.min_seeds) return;
    epic_->interpolate(from_gray, from_, to_gray, to_, dense_);
    for (int y = 0; y < h; ++y) {
      const auto* row = dense_.ptr<cv::Vec2f>(y);
      for (int x = 0; x < w; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
        // The interpolator leaves NaN where no seed is reachable: the estimator's flow stays there.
        if (consistent_[i] || !std::isfinite(row[x][0]) || !std::isfinite(row[x][1])) continue;
        out.flow[i] = row[x][0];
        out.flow[plane + i] = row[x][1];
        ++filled_;
      }
    }
  }

 private:
  std::shared_ptr<Net> net_;
  EdgeAwareFillOptions options_;
  cv::Ptr<cv::ximgproc::EdgeAwareInterpolator> epic_;
  // scratch, allocated once per size
  FlowField backward_;
  std::vector<std::uint8_t> consistent_;
  std::vector<cv::Point2f> from_, to_;
  cv::Mat dense_;
  std::size_t filled_ = 0;
};

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/flow: the FlowEstimator concept (per-frame features computed once, dense flow + confidence per pair).
#pragma once

#include <concepts>

#include "flowslam/flow/flow_field.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A dense two-frame optical-flow estimator.
///
/// **Contract.** `E::FrameFeatures` is everything the estimator needs to know about one frame; `prepare(gray)`
/// computes it from an 8-bit grayscale image once, and the same features are then reused for every pair the frame
/// takes part in, as source or as target (a SLAM front end prepares each new frame once and pairs it with the cached
/// features of the previous frame or keyframes). `estimate(from, to)` returns the forward flow from → to at the
/// frames' full resolution (2 × H × W, pixels, I_from(p) ≈ I_to(p + f(p)), pixel-centre coordinates), a per-axis
/// confidence in [0, 1] (1 = sure; the estimator documents its meaning) and the number of update iterations it used;
/// `estimate(from, to, out)` writes into a caller-owned field so that a warmed-up loop does not allocate. Both
/// frames must have the same size. An estimator instance keeps scratch state and serves one thread at a time;
/// FrameFeatures are immutable once prepared and may be shared between pairs (and threads).
template <class E>
concept FlowEstimator = requires(E& est, const GrayImageView& gray, const typename E::FrameFeatures& a,
                                 const typename E::FrameFeatures& b, FlowField& out) {
  typename E::FrameFeatures;
  { est.prepare(gray) } -> std::convertible_to<typename E::FrameFeatures>;
  { est.estimate(a, b) } -> std::same_as<FlowField>;
  { est.estimate(a, b, out) } -> std::same_as<void>;
};

FLOWSLAM_END_NAMESPACE

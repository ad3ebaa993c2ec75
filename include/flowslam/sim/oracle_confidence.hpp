// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: a network's flow with the confidence it would have if it knew its own error (an ablation for Q2).
#pragma once

#include <cmath>
#include <memory>
#include <utility>

#include "flowslam/core/error.hpp"
#include "flowslam/flow/flow_estimator.hpp"
#include "flowslam/flow/flow_field.hpp"
#include "flowslam/sim/oracle_flow.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// What an oracle confidence knows: the Laplace reading of the error, or only whether the flow is right.
enum class OracleConfidenceKind {
  laplace,  ///< per axis c_a = exp(−|e_a| / b0): FlowGRU's c = exp(−b/b0) with its Laplace scale b = the true |e_a|
  correct,  ///< c_x = c_y = 1 where ‖e‖ < 2 px (FlowAssociation's radius), else 0: the match's correctness
};

/// The flow of `Net` with its confidence replaced by the one its error on a synthetic sequence calls for (e = f − f*,
/// f* the exact flow of OracleFlow; `OracleConfidenceKind`), b0 = 2 px / ln(1/0.3) = 1.661 px, so that the laplace
/// c > 0.3 exactly where the axis error is below 2 px; 0 where the exact flow is undefined (occluded, out of view, a
/// moving body). The flow itself, and its iteration count, are the network's, untouched. What OF-U reaches with a
/// perfectly informed confidence and the network's own flow: it separates the confidence's share of Q2 from the
/// flow's. Not a method: it reads the simulator.
///
/// **Contract.** As OracleFlow's: `prepare` once per frame of the sequence, in order, from frame 0 (FlowAssociation
/// does that); the network's features are prepared from the same image. One thread at a time.
template <FlowEstimator Net>
class OracleConfidence {
 public:
  struct FrameFeatures {
    typename Net::FrameFeatures net;
    OracleFlow::FrameFeatures exact;
  };

  /// FlowGRUNet's b0 = 2 / ln(1/0.3) px: c > 0.3 ⟺ |e| < 2 px.
  static inline const float kB0 = kConfidenceB0;
  /// FlowAssociation's radius: a flow this close to the truth finds the right keypoint.
  static constexpr float kCorrectPx = 2.0f;

  OracleConfidence(std::shared_ptr<Net> net, SequenceSpec spec,
                   OracleConfidenceKind kind = OracleConfidenceKind::laplace, const OracleFlowOptions& opt = {})
      : net_(std::move(net)), oracle_(std::move(spec), opt), kind_(kind) {
    if (!net_) throw Error("OracleConfidence: no network");
  }

  [[nodiscard]] FrameFeatures prepare(const GrayImageView& gray) {
    return {net_->prepare(gray), oracle_.prepare(gray)};
  }

  [[nodiscard]] FlowField estimate(const FrameFeatures& from, const FrameFeatures& to) {
    FlowField out;
    estimate(from, to, out);
    return out;
  }

  void estimate(const FrameFeatures& from, const FrameFeatures& to, FlowField& out) {
    net_->estimate(from.net, to.net, out);
    oracle_.estimate(from.exact, to.exact, exact_);
    if (exact_.width != out.width || exact_.height != out.height)
      throw Error("OracleConfidence: the network's flow and the sequence differ in size");
    const std::size_t plane = out.plane();
    float* c = out.confidence.data();
    for (std::size_t k = 0; k < plane; ++k) {
      if (exact_.confidence[k] == 0.0f) {  // OracleFlow's mark of an undefined pixel (both axes)
        c[k] = c[plane + k] = 0.0f;
        continue;
      }
      const float ex = out.flow[k] - exact_.flow[k];
      const float ey = out.flow[plane + k] - exact_.flow[plane + k];
      if (kind_ == OracleConfidenceKind::laplace) {
        c[k] = confidence_of_error(ex);
        c[plane + k] = confidence_of_error(ey);
      } else {
        c[k] = c[plane + k] = ex * ex + ey * ey < kCorrectPx * kCorrectPx ? 1.0f : 0.0f;
      }
    }
  }

 private:
  std::shared_ptr<Net> net_;
  OracleFlow oracle_;
  OracleConfidenceKind kind_;
  FlowField exact_;  ///< scratch: the exact flow of the current pair (allocated once)
};

}  // namespace sim
FLOWSLAM_END_NAMESPACE

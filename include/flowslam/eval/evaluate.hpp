// SPDX-License-Identifier: BSD-3-Clause
// flowslam/eval: one call from two trajectories to the full report (association, alignment, ATE, RPE, coverage).
#pragma once

#include <cstdio>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/eval/association.hpp"
#include "flowslam/eval/ate.hpp"
#include "flowslam/eval/rpe.hpp"
#include "flowslam/eval/statistics.hpp"
#include "flowslam/io/detail/parse.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// One end of an evaluation range over the ground truth: a GT frame index ("120"), a time in seconds after the first
/// GT stamp ("12.5s"), or a fraction of the GT frames ("76%", as the paper scores UZH-FPV In.45.9 on its first 76 %).
struct RangeBound {
  enum class Kind { frame, seconds, percent } kind = Kind::frame;
  double value = 0.0;

  /// Parses "N", "Xs" or "P%"; throws flowslam::Error on anything else.
  [[nodiscard]] static RangeBound parse(std::string_view text) {
    RangeBound b;
    std::string_view body = text;
    if (!body.empty() && body.back() == 's') {
      b.kind = Kind::seconds;
      body.remove_suffix(1);
    } else if (!body.empty() && body.back() == '%') {
      b.kind = Kind::percent;
      body.remove_suffix(1);
    }
    const auto v = detail::parse_finite_double(body);
    if (!v || *v < 0.0 || (b.kind == Kind::frame && *v != static_cast<double>(static_cast<long long>(*v))) ||
        (b.kind == Kind::percent && *v > 100.0)) {
      throw Error("range bound '" + std::string(text) +
                  "' is not a frame index (N), a time after the first GT stamp (Xs) or a percentage (P%)");
    }
    b.value = *v;
    return b;
  }

  /// The first GT index at or after this bound.
  [[nodiscard]] std::size_t resolve(const Trajectory& gt) const {
    const std::size_t n = gt.size();
    switch (kind) {
      case Kind::frame:
        return std::min(n, static_cast<std::size_t>(value));
      case Kind::percent:
        return std::min(n, static_cast<std::size_t>(std::ceil(value / 100.0 * static_cast<double>(n) - 1e-9)));
      case Kind::seconds: {
        if (!gt.has_timestamps()) throw Error("a range in seconds needs a ground truth with time stamps");
        const TimestampNs t = gt.stamps_ns.front() + static_cast<TimestampNs>(std::llround(value * 1e9));
        return static_cast<std::size_t>(std::lower_bound(gt.stamps_ns.begin(), gt.stamps_ns.end(), t) -
                                        gt.stamps_ns.begin());
      }
    }
    return n;
  }
};

struct EvaluationConfig {
  AssociationMethod association = AssociationMethod::rpg;
  std::optional<double> max_diff_s;  ///< default: 0.02 s for rpg, 0.01 s for evo
  TimeArithmetic time_arithmetic = TimeArithmetic::peer;
  AlignmentConfig alignment;
  std::optional<RangeBound> start;  ///< GT range [start, end) evaluated; default the whole GT
  std::optional<RangeBound> end;
  std::vector<double> relative_lengths;  ///< rpg sub-trajectory lengths [m]; empty: 10…50 % of the GT path
};

/// rpg relative-error statistics at one length.
struct RelativeErrorSummary {
  double length = 0.0;
  ErrorStatistics trans;
  ErrorStatistics trans_perc;
  ErrorStatistics rot_deg;
};

struct EvaluationReport {
  std::size_t n_gt = 0;         ///< GT poses inside the range
  std::size_t n_est = 0;        ///< estimated poses
  std::size_t n_matched = 0;    ///< associated pairs
  double coverage = 0.0;        ///< fraction of the GT poses in range that have an estimate (see time_coverage)
  double scale = 1.0;           ///< the alignment scale s
  Sim3d T_gt_est;               ///< the alignment
  ErrorStatistics ate_t;        ///< [GT units]
  ErrorStatistics ate_r_deg;    ///< standard ATE_R (rotation from the position alignment)
  ErrorStatistics ate_r_fitted_deg;  ///< ATE_R with the rotation fitted to the orientations
  ErrorStatistics rpe_t_1frame;      ///< evo RPE, delta 1 frame, consecutive, not scaled
  ErrorStatistics rpe_r_1frame_deg;
  std::vector<RelativeErrorSummary> relative;  ///< rpg sub-trajectory errors (scale-corrected)
  PairedPoses pairs;                           ///< the associated poses (estimate not aligned)
};

/// Rows [b, e) of a trajectory, every per-pose field included.
[[nodiscard]] inline Trajectory slice_trajectory(const Trajectory& t, std::size_t b, std::size_t e) {
  const auto slice = [b, e](const auto& v) {
    using V = std::decay_t<decltype(v)>;
    return v.empty() ? V{} : V(v.begin() + static_cast<std::ptrdiff_t>(b), v.begin() + static_cast<std::ptrdiff_t>(e));
  };
  Trajectory out;
  out.poses = slice(t.poses);
  out.file_rotations = slice(t.file_rotations);
  out.stamps_ns = slice(t.stamps_ns);
  out.stamps_s = t.stamps_s.size() == t.stamps_ns.size() ? slice(t.stamps_s) : std::vector<double>{};
  return out;
}

/// The ground truth restricted to [start, end).
[[nodiscard]] inline Trajectory slice_ground_truth(const Trajectory& gt, const EvaluationConfig& config,
                                                   std::size_t* first_index = nullptr) {
  const std::size_t b = config.start ? config.start->resolve(gt) : 0;
  const std::size_t e = config.end ? config.end->resolve(gt) : gt.size();
  if (b >= e) throw Error("the evaluation range [start, end) selects no ground-truth pose");
  if (first_index != nullptr) *first_index = b;
  return slice_trajectory(gt, b, e);
}

/// Pairs `est` with `gt` (already sliced) by the configured method.
[[nodiscard]] inline Association associate(const Trajectory& est, const Trajectory& gt, const EvaluationConfig& config) {
  switch (config.association) {
    case AssociationMethod::row:
      return associate_by_row(est.size(), gt.size());
    case AssociationMethod::rpg:
    case AssociationMethod::evo:
      if (!est.has_timestamps() || !gt.has_timestamps()) {
        throw Error("time-stamp association needs time stamps in both files (use row association for KITTI/TartanAir)");
      }
    {
      const bool rpg = config.association == AssociationMethod::rpg;
      const double max_diff_s = config.max_diff_s.value_or(rpg ? kRpgMaxDiffS : kEvoMaxDiffS);
      if (config.time_arithmetic == TimeArithmetic::exact) {
        const std::span<const TimestampNs> e(est.stamps_ns), g(gt.stamps_ns);
        const auto max_ns = static_cast<TimestampNs>(std::llround(max_diff_s * 1e9));
        return rpg ? associate_rpg(e, g, max_ns) : associate_evo(e, g, max_ns);
      }
      const std::vector<double> es = est.seconds(), gs = gt.seconds();
      const std::span<const double> e(es), g(gs);
      return rpg ? associate_rpg(e, g, max_diff_s) : associate_evo(e, g, max_diff_s);
    }
  }
  return {};
}

namespace detail {
inline TimestampNs median_step(const std::vector<TimestampNs>& t) {
  if (t.size() < 2) return 0;
  std::vector<TimestampNs> d(t.size() - 1);
  for (std::size_t k = 1; k < t.size(); ++k) d[k - 1] = t[k] - t[k - 1];
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}
}  // namespace detail

/// The fraction of GT poses that have an estimate. One GT pose per frame (TartanAir, KITTI, flowslam's generator):
/// the share of GT frames with an associated estimate. With a denser GT (EuRoC's 200 Hz against 20 Hz images) a GT
/// pose counts as covered when an associated estimate lies within half a frame interval of it (h = ½ max(median
/// estimate step, median GT step), strict), so a run that tracked every frame scores 1 and a 4 s gap in 60 s 0.93.
[[nodiscard]] inline double time_coverage(const std::vector<TimestampNs>& gt_stamps,
                                          std::vector<TimestampNs> matched_est_stamps) {
  if (gt_stamps.empty()) return 0.0;
  std::sort(matched_est_stamps.begin(), matched_est_stamps.end());
  const TimestampNs h = std::max(detail::median_step(matched_est_stamps), detail::median_step(gt_stamps)) / 2;
  std::size_t covered = 0;
  std::size_t i = 0;
  for (const TimestampNs t : gt_stamps) {
    while (i < matched_est_stamps.size() && matched_est_stamps[i] <= t - h) ++i;
    if (i < matched_est_stamps.size() && matched_est_stamps[i] < t + h) ++covered;
  }
  return static_cast<double>(covered) / static_cast<double>(gt_stamps.size());
}

/// Evaluates an estimate against a ground truth; throws flowslam::Error when nothing can be associated or aligned.
[[nodiscard]] inline EvaluationReport evaluate_trajectory(const Trajectory& gt_full, const Trajectory& est_full,
                                                          const EvaluationConfig& config) {
  EvaluationReport rep;
  const bool by_row = config.association == AssociationMethod::row;
  std::size_t first = 0;
  const Trajectory gt = slice_ground_truth(gt_full, config, &first);
  Trajectory est_sliced;
  if (by_row && (config.start || config.end)) {
    // Row pairing applies the same index range to the estimate.
    if (est_full.size() != gt_full.size()) {
      (void)associate_by_row(est_full.size(), gt_full.size());  // throws with the counts
    }
    est_sliced = slice_trajectory(est_full, first, first + gt.size());
  }
  const Trajectory& est = by_row && (config.start || config.end) ? est_sliced : est_full;
  rep.n_gt = gt.size();
  rep.n_est = est.size();
  const Association assoc = associate(est, gt, config);
  rep.n_matched = assoc.size();
  if (assoc.size() == 0) throw Error("no estimated pose could be associated with the ground truth");
  if (by_row) {
    rep.coverage = static_cast<double>(assoc.size()) / static_cast<double>(gt.size());
  } else {
    std::vector<TimestampNs> matched;
    for (const std::size_t i : assoc.est_index) matched.push_back(est.stamps_ns[i]);
    rep.coverage = time_coverage(gt.stamps_ns, std::move(matched));
  }

  for (std::size_t k = 0; k < assoc.size(); ++k) {
    rep.pairs.est.push_back(est.poses[assoc.est_index[k]]);
    rep.pairs.gt.push_back(gt.poses[assoc.gt_index[k]]);
    if (!est.file_rotations.empty()) rep.pairs.est_file_rotations.push_back(est.file_rotations[assoc.est_index[k]]);
    if (!gt.file_rotations.empty()) rep.pairs.gt_file_rotations.push_back(gt.file_rotations[assoc.gt_index[k]]);
  }
  rep.T_gt_est = align_trajectory(rep.pairs, config.alignment);
  rep.scale = rep.T_gt_est.scale();

  const AbsoluteErrors abs_err = absolute_errors(rep.pairs, rep.T_gt_est);
  rep.ate_t = compute_statistics(abs_err.trans);
  rep.ate_r_deg = compute_statistics(abs_err.rot_deg);
  rep.ate_r_fitted_deg = compute_statistics(orientation_fitted_rot_errors_deg(rep.pairs));

  const RelativeErrors rpe = relative_pose_errors(rep.pairs, RpeConfig{});
  rep.rpe_t_1frame = compute_statistics(rpe.trans);
  rep.rpe_r_1frame_deg = compute_statistics(rpe.rot_deg);

  // rpg: the default lengths come from the whole (raw, in-range) GT path, the errors from the associated pairs.
  const std::vector<double> lengths = config.relative_lengths.empty()
                                          ? rpg_default_lengths(distances_from_start(gt.poses).back())
                                          : config.relative_lengths;
  const std::vector<double> paired_gt_distances = distances_from_start(rep.pairs.gt);
  for (const double L : lengths) {
    if (!(L > 0.0)) continue;
    const SubTrajectoryErrors sub = rpg_relative_errors(rep.pairs, paired_gt_distances, L, rep.scale);
    rep.relative.push_back(RelativeErrorSummary{L, compute_statistics(sub.trans), compute_statistics(sub.trans_perc),
                                                compute_statistics(sub.rot_deg)});
  }
  return rep;
}

// ---- output ------------------------------------------------------------------------------------------------------

namespace detail {
inline std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
inline std::string json_stats(const ErrorStatistics& s) {
  return "{\"rmse\": " + json_number(s.rmse) + ", \"mean\": " + json_number(s.mean) + ", \"median\": " +
         json_number(s.median) + ", \"std\": " + json_number(s.std) + ", \"min\": " + json_number(s.min) +
         ", \"max\": " + json_number(s.max) + ", \"n\": " + std::to_string(s.n) + "}";
}
}  // namespace detail

/// The report as a JSON object (the keys flowslam_eval's --json promises, plus the full statistics).
[[nodiscard]] inline std::string to_json(const EvaluationReport& r) {
  using detail::json_number;
  using detail::json_stats;
  std::string s = "{\n";
  s += "  \"ate_t_rmse\": " + json_number(r.ate_t.rmse) + ",\n";
  s += "  \"ate_r_rmse_deg\": " + json_number(r.ate_r_deg.rmse) + ",\n";
  s += "  \"ate_r_fitted_rmse_deg\": " + json_number(r.ate_r_fitted_deg.rmse) + ",\n";
  s += "  \"rpe_t_1frame_rmse\": " + json_number(r.rpe_t_1frame.rmse) + ",\n";
  s += "  \"rpe_r_1frame_rmse_deg\": " + json_number(r.rpe_r_1frame_deg.rmse) + ",\n";
  s += "  \"scale\": " + json_number(r.scale) + ",\n";
  s += "  \"n_matched\": " + std::to_string(r.n_matched) + ",\n";
  s += "  \"n_gt\": " + std::to_string(r.n_gt) + ",\n";
  s += "  \"n_est\": " + std::to_string(r.n_est) + ",\n";
  s += "  \"coverage\": " + json_number(r.coverage) + ",\n";
  s += "  \"ate_t\": " + json_stats(r.ate_t) + ",\n";
  s += "  \"ate_r_deg\": " + json_stats(r.ate_r_deg) + ",\n";
  s += "  \"ate_r_fitted_deg\": " + json_stats(r.ate_r_fitted_deg) + ",\n";
  s += "  \"rpe_t_1frame\": " + json_stats(r.rpe_t_1frame) + ",\n";
  s += "  \"rpe_r_1frame_deg\": " + json_stats(r.rpe_r_1frame_deg) + ",\n";
  s += "  \"relative\": [";
  for (std::size_t k = 0; k < r.relative.size(); ++k) {
    const auto& rel = r.relative[k];
    s += std::string(k ? ",\n" : "\n") + "    {\"length\": " + json_number(rel.length) +
         ", \"trans\": " + json_stats(rel.trans) + ", \"trans_perc\": " + json_stats(rel.trans_perc) +
         ", \"rot_deg\": " + json_stats(rel.rot_deg) + "}";
  }
  s += r.relative.empty() ? "]\n" : "\n  ]\n";
  s += "}\n";
  return s;
}

/// An evo-like plain-text table of the report.
[[nodiscard]] inline std::string to_table(const EvaluationReport& r) {
  std::string s;
  char buf[512];
  std::snprintf(buf, sizeof buf, "matched %zu of %zu GT poses (coverage %.1f %%), %zu estimated poses, scale %.6f\n",
                r.n_matched, r.n_gt, 100.0 * r.coverage, r.n_est, r.scale);
  s += buf;
  std::snprintf(buf, sizeof buf, "%-22s %12s %12s %12s %12s %12s %12s\n", "metric", "rmse", "mean", "median", "std",
                "min", "max");
  s += buf;
  const auto row = [&](const char* name, const ErrorStatistics& e) {
    std::snprintf(buf, sizeof buf, "%-22s %12.6f %12.6f %12.6f %12.6f %12.6f %12.6f\n", name, e.rmse, e.mean, e.median,
                  e.std, e.min, e.max);
    s += buf;
  };
  row("ATE_T [m]", r.ate_t);
  row("ATE_R [deg]", r.ate_r_deg);
  row("ATE_R fitted [deg]", r.ate_r_fitted_deg);
  row("RPE_T 1 frame [m]", r.rpe_t_1frame);
  row("RPE_R 1 frame [deg]", r.rpe_r_1frame_deg);
  char label[64];
  for (const auto& rel : r.relative) {
    std::snprintf(label, sizeof label, "RE_T %.2f m [m]", rel.length);
    row(label, rel.trans);
    std::snprintf(label, sizeof label, "RE_R %.2f m [deg]", rel.length);
    row(label, rel.rot_deg);
  }
  return s;
}

FLOWSLAM_END_NAMESPACE

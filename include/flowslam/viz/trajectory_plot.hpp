// SPDX-License-Identifier: BSD-3-Clause
// flowslam/viz: top-down picture of a ground truth and an aligned estimate (axes, scale bar, legend), drawn with OpenCV.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/core/types.hpp"
#include "flowslam/eval/evaluate.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

struct TrajectoryPlotOptions {
  int width = 900;
  int height = 720;
  std::string title;
};

namespace detail {
/// A "nice" length (1, 2 or 5 × 10^k) close to a fifth of `extent`, for the scale bar and the grid.
inline double nice_step(double extent) {
  const double raw = extent / 5.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}
}  // namespace detail

/// Draws the GT positions and the aligned estimate (T_gt_est applied) of a report, viewed from above: the view plane
/// is spanned by the two principal axes of the GT positions (the top-down view whatever the world's up axis), its
/// coordinates in GT units. Returns a BGR 8-bit image.
[[nodiscard]] inline cv::Mat plot_trajectories(const EvaluationReport& report, const TrajectoryPlotOptions& options = {}) {
  cv::Mat img(options.height, options.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const std::size_t n = report.pairs.size();
  if (n == 0) return img;

  std::vector<Vec3d> gt(n), est(n);
  Vec3d mean = Vec3d::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    gt[k] = report.pairs.gt[k].translation();
    est[k] = report.T_gt_est * report.pairs.est[k].translation();
    mean += gt[k];
  }
  mean /= static_cast<double>(n);
  Mat3d cov = Mat3d::Zero();
  for (const Vec3d& p : gt) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Mat3d> eig(cov);
  const Vec3d axis_u = eig.eigenvectors().col(2);  // largest spread: horizontal
  const Vec3d axis_v = eig.eigenvectors().col(1);

  const auto to2d = [&](const Vec3d& p) { return Vec2d((p - mean).dot(axis_u), (p - mean).dot(axis_v)); };
  Vec2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (std::size_t k = 0; k < n; ++k) {
    for (const Vec2d& q : {to2d(gt[k]), to2d(est[k])}) {
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
  }
  const int margin = 70;
  const double extent = std::max({hi.x() - lo.x(), hi.y() - lo.y(), 1e-9});
  const double px_per_unit = std::min((options.width - 2.0 * margin) / std::max(hi.x() - lo.x(), 1e-9),
                                      (options.height - 2.0 * margin - 40) / std::max(hi.y() - lo.y(), 1e-9));
  const Vec2d centre = 0.5 * (lo + hi);
  const auto to_px = [&](const Vec2d& q) {
    return cv::Point(static_cast<int>(std::lround(options.width / 2.0 + (q.x() - centre.x()) * px_per_unit)),
                     static_cast<int>(std::lround(options.height / 2.0 + 20 - (q.y() - centre.y()) * px_per_unit)));
  };

  // Grid and axes ticks every `step` GT units.
  const double step = detail::nice_step(extent);
  const cv::Scalar grid(230, 230, 230), ink(40, 40, 40);
  char label[128];
  for (double x = std::ceil((centre.x() - options.width / 2.0 / px_per_unit) / step) * step;
       x < centre.x() + options.width / 2.0 / px_per_unit; x += step) {
    const int u = to_px(Vec2d(x, centre.y())).x;
    cv::line(img, {u, 40}, {u, options.height - 30}, grid, 1);
    std::snprintf(label, sizeof label, "%g", x);
    cv::putText(img, label, {u + 2, options.height - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.38, ink, 1, cv::LINE_AA);
  }
  for (double y = std::ceil((centre.y() - (options.height / 2.0) / px_per_unit) / step) * step;
       y < centre.y() + options.height / 2.0 / px_per_unit; y += step) {
    const int v = to_px(Vec2d(centre.x(), y)).y;
    if (v < 40 || v > options.height - 30) continue;
    cv::line(img, {0, v}, {options.width, v}, grid, 1);
    std::snprintf(label, sizeof label, "%g", y);
    cv::putText(img, label, {4, v - 3}, cv::FONT_HERSHEY_SIMPLEX, 0.38, ink, 1, cv::LINE_AA);
  }

  const cv::Scalar gt_colour(120, 120, 120), est_colour(200, 90, 20);
  for (std::size_t k = 1; k < n; ++k) cv::line(img, to_px(to2d(gt[k - 1])), to_px(to2d(gt[k])), gt_colour, 4, cv::LINE_AA);
  for (std::size_t k = 1; k < n; ++k) cv::line(img, to_px(to2d(est[k - 1])), to_px(to2d(est[k])), est_colour, 2, cv::LINE_AA);
  cv::circle(img, to_px(to2d(gt.front())), 6, cv::Scalar(40, 160, 40), cv::FILLED, cv::LINE_AA);

  // Title, legend, scale bar.
  if (!options.title.empty()) {
    cv::putText(img, options.title, {12, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.6, ink, 1, cv::LINE_AA);
  }
  const int lx = options.width - 290;
  const int ly = 62;
  cv::rectangle(img, {lx - 10, ly - 14}, {options.width - 8, ly + 50}, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(img, {lx - 10, ly - 14}, {options.width - 8, ly + 50}, grid, 1);
  cv::line(img, {lx, ly}, {lx + 30, ly}, gt_colour, 4, cv::LINE_AA);
  cv::putText(img, "ground truth", {lx + 38, ly + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, ink, 1, cv::LINE_AA);
  cv::line(img, {lx, ly + 18}, {lx + 30, ly + 18}, est_colour, 2, cv::LINE_AA);
  std::snprintf(label, sizeof label, "estimate (aligned, s = %.4g)", report.scale);
  cv::putText(img, label, {lx + 38, ly + 23}, cv::FONT_HERSHEY_SIMPLEX, 0.45, ink, 1, cv::LINE_AA);
  cv::circle(img, {lx + 15, ly + 36}, 5, cv::Scalar(40, 160, 40), cv::FILLED, cv::LINE_AA);
  cv::putText(img, "start", {lx + 38, ly + 41}, cv::FONT_HERSHEY_SIMPLEX, 0.45, ink, 1, cv::LINE_AA);
  const int bar_px = static_cast<int>(std::lround(step * px_per_unit));
  const cv::Point b0(margin, options.height - 40);
  cv::line(img, b0, b0 + cv::Point(bar_px, 0), ink, 3);
  std::snprintf(label, sizeof label, "%g m", step);
  cv::putText(img, label, b0 + cv::Point(bar_px / 2 - 12, -8), cv::FONT_HERSHEY_SIMPLEX, 0.5, ink, 1, cv::LINE_AA);
  std::snprintf(label, sizeof label, "ATE_T %.4g m   ATE_R %.3g deg (fitted %.3g deg)   %zu pairs", report.ate_t.rmse,
                report.ate_r_deg.rmse, report.ate_r_fitted_deg.rmse, report.n_matched);
  cv::putText(img, label, {12, 48}, cv::FONT_HERSHEY_SIMPLEX, 0.45, ink, 1, cv::LINE_AA);
  return img;
}

FLOWSLAM_END_NAMESPACE

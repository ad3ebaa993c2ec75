// SPDX-License-Identifier: BSD-3-Clause
// flowslam_eval: ATE/RPE of an estimated trajectory against a ground truth, reproducing evo and rpg exactly.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/eval/tartanair_kitti.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/viz/trajectory_plot.hpp"

namespace {

constexpr const char* kUsage = R"(usage: flowslam_eval GT EST [options]

Evaluates the estimated trajectory EST against the ground truth GT (docs/evaluation.md).

  --gt-format tum|euroc|kitti|tartanair   format of GT (default: from the extension: .csv euroc, else tum)
  --est-format tum|euroc|kitti|tartanair  format of EST (default: tum; kitti/tartanair when GT is one of those)
  --align sim3|se3|none|tartanair         alignment (default sim3, the monocular choice; tartanair = the
                                          TartanAir tool's scale formula, DROID-SLAM's ate_score)
  --n-align N                             fit the alignment on the first N pairs only (default: all)
  --assoc rpg|evo|row                     rpg/TUM one-to-one |dt| < 0.02 s (default for stamped files),
                                          evo nearest neighbour |dt| <= 0.01 s, or row pairing
                                          (default for KITTI/TartanAir)
  --max-diff SECONDS                      association threshold (default 0.02 rpg, 0.01 evo)
  --exact-time                            associate on integer ns (exact ties: lower index) instead of
                                          the peer tools' double seconds
  --allow-duplicate-stamps                keep repeated time stamps (as evo and rpg do) instead of failing
  --start B --end B                       evaluate GT range [start, end): frame index N, seconds after the
                                          first GT stamp Xs, or a percentage P%
  --lengths L1,L2,...                     rpg relative-error lengths in metres (default 10..50 % of the path)
  --tartanair-kitti                       also compute the TartanAir tool's KITTI score (row pairing; with
                                          its monocular rescale unless --align se3|none)
  --json FILE                             write the report as JSON
  --plot FILE.png                         draw the top-down view of GT and the aligned estimate
  -h, --help                              this text
)";

[[noreturn]] void usage_error(const std::string& message) {
  std::fprintf(stderr, "flowslam_eval: %s\n\n%s", message.c_str(), kUsage);
  std::exit(2);
}

flowslam::TrajectoryFormat format_arg(const std::string& value) {
  const auto f = flowslam::parse_trajectory_format(value);
  if (!f) usage_error("unknown trajectory format '" + value + "'");
  return *f;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace flowslam;
  std::vector<std::string> positional;
  std::optional<TrajectoryFormat> gt_format, est_format;
  std::optional<AssociationMethod> assoc;
  EvaluationConfig config;
  TrajectoryReadOptions read_options;
  std::string json_path, plot_path;
  bool tartanair_kitti = false;

  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error("option " + arg + " needs a value");
      return argv[++i];
    };
    if (arg == "-h" || arg == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (arg == "--gt-format") {
      gt_format = format_arg(value());
    } else if (arg == "--est-format") {
      est_format = format_arg(value());
    } else if (arg == "--align") {
      const std::string v = value();
      if (v == "sim3") config.alignment.method = AlignmentMethod::sim3;
      else if (v == "se3") config.alignment.method = AlignmentMethod::se3;
      else if (v == "none") config.alignment.method = AlignmentMethod::none;
      else if (v == "tartanair") config.alignment.method = AlignmentMethod::tartanair_sim3;
      else usage_error("unknown alignment '" + v + "'");
    } else if (arg == "--n-align") {
      const auto n = detail::parse_int64(value());
      if (!n || *n == 0) usage_error("--n-align takes a non-zero integer (negative: all)");
      config.alignment.n_align = static_cast<long>(*n);
    } else if (arg == "--assoc") {
      const std::string v = value();
      if (v == "rpg") assoc = AssociationMethod::rpg;
      else if (v == "evo") assoc = AssociationMethod::evo;
      else if (v == "row") assoc = AssociationMethod::row;
      else usage_error("unknown association '" + v + "'");
    } else if (arg == "--max-diff") {
      const auto d = detail::parse_finite_double(value());
      if (!d || *d <= 0.0) usage_error("--max-diff takes a positive number of seconds");
      config.max_diff_s = *d;
    } else if (arg == "--exact-time") {
      config.time_arithmetic = TimeArithmetic::exact;
    } else if (arg == "--allow-duplicate-stamps") {
      read_options.allow_duplicate_stamps = true;
    } else if (arg == "--start" || arg == "--end") {
      try {
        (arg == "--start" ? config.start : config.end) = RangeBound::parse(value());
      } catch (const Error& e) {
        usage_error(e.what());
      }
    } else if (arg == "--lengths") {
      for (const auto field : detail::split_fields(value(), ",")) {
        const auto L = detail::parse_finite_double(field);
        if (!L || *L <= 0.0) usage_error("--lengths takes positive lengths in metres, comma separated");
        config.relative_lengths.push_back(*L);
      }
    } else if (arg == "--tartanair-kitti") {
      tartanair_kitti = true;
    } else if (arg == "--json") {
      json_path = value();
    } else if (arg == "--plot") {
      plot_path = value();
    } else if (!arg.empty() && arg[0] == '-') {
      usage_error("unknown option " + arg);
    } else {
      positional.push_back(arg);
    }
  }
  if (positional.size() != 2) usage_error("expected two files, GT and EST");

  const auto default_format = [](const std::string& path) {
    return path.size() >= 4 && path.substr(path.size() - 4) == ".csv" ? TrajectoryFormat::euroc : TrajectoryFormat::tum;
  };
  const TrajectoryFormat gf = gt_format.value_or(default_format(positional[0]));
  const TrajectoryFormat ef = est_format.value_or(format_has_timestamps(gf) ? TrajectoryFormat::tum : gf);
  config.association = assoc.value_or(format_has_timestamps(gf) && format_has_timestamps(ef)
                                          ? AssociationMethod::rpg
                                          : AssociationMethod::row);
  try {
    const Trajectory gt = read_trajectory(positional[0], gf, read_options);
    const Trajectory est = read_trajectory(positional[1], ef, read_options);
    const EvaluationReport report = evaluate_trajectory(gt, est, config);
    std::fputs(to_table(report).c_str(), stdout);
    std::string json = to_json(report);
    if (tartanair_kitti) {
      const bool scaled = config.alignment.method == AlignmentMethod::sim3 ||
                          config.alignment.method == AlignmentMethod::tartanair_sim3;
      const auto k = tartanair_kitti_score(gt.poses, est.poses, scaled);
      std::printf("TartanAir KITTI score: %.6f deg/m, %.6f (translation ratio), rescale %.6f\n", k.rot_deg_per_m,
                  k.trans_ratio, k.rescale);
      json.insert(json.size() - 3, ",\n  \"tartanair_kitti_score\": [" + detail::json_number(k.rot_deg_per_m) + ", " +
                                       detail::json_number(k.trans_ratio) + "]");
    }
    if (!json_path.empty()) {
      std::ofstream out(json_path);
      out << json;
      if (!out) throw Error("cannot write '" + json_path + "'");
    }
    if (!plot_path.empty()) {
      TrajectoryPlotOptions plot_options;
      plot_options.title = std::filesystem::path(positional[1]).filename().string() + " vs " +
                           std::filesystem::path(positional[0]).filename().string();
      if (!cv::imwrite(plot_path, plot_trajectories(report, plot_options))) {
        throw Error("cannot write the plot '" + plot_path + "'");
      }
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "flowslam_eval: %s\n", e.what());
    return 1;
  }
  return 0;
}

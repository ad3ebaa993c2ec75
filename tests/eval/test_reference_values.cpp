// SPDX-License-Identifier: BSD-3-Clause
// Every ATE/RPE value that evo, rpg_trajectory_evaluation and the TartanAir tool computed on the real trajectories
// of ../shared/data/trajectories (reference_values.json) is reproduced here.
#include <cmath>
#include <string>

#include <catch2/catch.hpp>

#include "flowslam/eval/evaluate.hpp"
#include "flowslam/eval/tartanair_kitti.hpp"
#include "flowslam/io/trajectory.hpp"
#include "support/data.hpp"
#include "support/mini_json.hpp"

using namespace flowslam;
using flowslam::testing::Json;

namespace {

TrajectoryFormat format_of(const std::string& name) {
  if (name == "tum") return TrajectoryFormat::tum;
  if (name == "euroc_csv") return TrajectoryFormat::euroc;
  if (name == "kitti") return TrajectoryFormat::kitti;
  if (name == "tartan_xyz_qxyzw_no_stamp") return TrajectoryFormat::tartanair;
  throw std::runtime_error("unknown format " + name);
}

struct Case {
  std::string id;
  Trajectory gt;
  Trajectory est;
  bool stamped = false;
  double tol = 1e-6;  // reference/trajectory-evaluation.md §3 and the data README: 1e-6, about 1e-4 on V102
};

Case load_case(const std::filesystem::path& dir, const Json refs, const std::string& id) {
  const Json c = refs[id];
  Case out;
  out.id = id;
  // The peers' files repeat a few stamps (V102.txt, fr2_desk_groundtruth.txt): evaluate them as evo and rpg do.
  const TrajectoryReadOptions keep_duplicates{.allow_duplicate_stamps = true};
  out.gt = read_trajectory(dir / c["gt"].str(), format_of(c["gt_format"].str()), keep_duplicates);
  out.est = read_trajectory(dir / c["est"].str(), format_of(c["est_format"].str()), keep_duplicates);
  out.stamped = out.gt.has_timestamps() && out.est.has_timestamps();
  if (id == "evo/V102") out.tol = 1e-4;  // two exact 5 ms ties: the pairing depends on the time representation
  return out;
}

void require_close(double actual, double expected, double rel_tol, const std::string& what) {
  INFO(what << ": flowslam " << actual << " vs reference " << expected);
  const double scale = std::max(std::abs(expected), 1e-12);
  CHECK(std::abs(actual - expected) / scale <= rel_tol);
}

EvaluationConfig config_for(AssociationMethod assoc, AlignmentMethod align, long n_align) {
  EvaluationConfig cfg;
  cfg.association = assoc;
  cfg.alignment = {align, n_align};
  return cfg;
}

const char* const kCases[] = {"evo/KITTI_00_ORB",    "evo/KITTI_00_SPTAM",      "evo/V102",
                              "evo/fr1_xyz_ORB_kf_mono", "evo/fr1_xyz_rgbdslam", "evo/fr2_desk_ORB",
                              "evo/fr2_desk_ORB_kf_mono", "tartanair/sample"};

}  // namespace

TEST_CASE("evo v1.36.5 ATE and RPE values are reproduced", "[eval][reference]") {
  FLOWSLAM_REQUIRE_DATA(dir, "trajectories");
  const Json refs = flowslam::testing::read_json_file((dir / "reference_values.json").string());
  for (const char* id : kCases) {
    const Case c = load_case(dir, refs, id);
    const Json evo = refs[id]["evo_v1.36.5"];
    const AssociationMethod assoc = c.stamped ? AssociationMethod::evo : AssociationMethod::row;
    struct Mode {
      const char* prefix;
      AlignmentMethod method;
      long n;
    };
    for (const Mode m : {Mode{"se3", AlignmentMethod::se3, -1}, Mode{"sim3", AlignmentMethod::sim3, -1},
                         Mode{"sim3_first100", AlignmentMethod::sim3, 100}}) {
      const std::string p = m.prefix;
      if (!evo.has(p + "_ate_t_rmse")) continue;
      const EvaluationReport r = evaluate_trajectory(c.gt, c.est, config_for(assoc, m.method, m.n));
      INFO(c.id << " " << p);
      REQUIRE(r.n_matched == static_cast<std::size_t>(evo["n_matched"].num()));
      require_close(r.ate_t.rmse, evo[p + "_ate_t_rmse"].num(), c.tol, "ate_t_rmse");
      require_close(r.ate_t.mean, evo[p + "_ate_t_mean"].num(), c.tol, "ate_t_mean");
      require_close(r.ate_t.max, evo[p + "_ate_t_max"].num(), c.tol, "ate_t_max");
      require_close(r.ate_r_deg.rmse, evo[p + "_ate_r_deg_rmse"].num(), c.tol, "ate_r_deg_rmse");
      require_close(r.ate_r_deg.mean, evo[p + "_ate_r_deg_mean"].num(), c.tol, "ate_r_deg_mean");
      require_close(r.ate_r_deg.max, evo[p + "_ate_r_deg_max"].num(), c.tol, "ate_r_deg_max");
      require_close(r.scale, evo[p + "_scale"].num(), c.tol, "scale");
      if (p == "se3") {
        require_close(r.rpe_t_1frame.rmse, evo["rpe_t_1frame_notaligned_rmse"].num(), c.tol, "rpe_t_1frame");
        require_close(r.rpe_r_1frame_deg.rmse, evo["rpe_r_deg_1frame_notaligned_rmse"].num(), c.tol, "rpe_r_1frame");
      }
    }
    if (evo.has("rpe_t_10m_mean")) {  // KITTI: evo_rpe -d L -u m (consecutive pairs on the estimate's path)
      const Association a = associate_by_row(c.est.size(), c.gt.size());
      PairedPoses pairs{c.est.poses, c.gt.poses, c.est.file_rotations, c.gt.file_rotations};
      REQUIRE(a.size() == pairs.size());
      for (const int L : {10, 20, 30, 40, 50}) {
        RpeConfig rc;
        rc.delta = L;
        rc.unit = RpeDeltaUnit::meters;
        const auto rel = relative_pose_errors(pairs, rc);
        const auto s = compute_statistics(rel.trans);
        INFO(c.id << " RPE " << L << " m");
        require_close(s.mean, evo["rpe_t_" + std::to_string(L) + "m_mean"].num(), c.tol, "rpe mean");
        if (L == 10) {
          require_close(s.mean, evo["rpe_t_10m_consecutive_notaligned_mean"].num(), c.tol, "rpe 10 m mean");
          require_close(s.rmse, evo["rpe_t_10m_consecutive_notaligned_rmse"].num(), c.tol, "rpe 10 m rmse");
        }
      }
    }
  }
}

TEST_CASE("rpg_trajectory_evaluation ATE and relative errors are reproduced", "[eval][reference]") {
  FLOWSLAM_REQUIRE_DATA(dir, "trajectories");
  const Json refs = flowslam::testing::read_json_file((dir / "reference_values.json").string());
  int blocks = 0;
  for (const char* id : kCases) {
    if (!refs[id].has("rpg_tool_8c8ceec")) continue;
    const Case c = load_case(dir, refs, id);
    for (const auto& [key, block] : refs[id]["rpg_tool_8c8ceec"].members()) {
      const AlignmentMethod method = key.rfind("sim3", 0) == 0 ? AlignmentMethod::sim3 : AlignmentMethod::se3;
      const long n = std::stol(key.substr(key.find('_') + 1));
      const EvaluationReport r = evaluate_trajectory(c.gt, c.est, config_for(AssociationMethod::rpg, method, n));
      INFO(c.id << " rpg " << key);
      ++blocks;
      REQUIRE(r.n_matched == static_cast<std::size_t>(block["n"].num()));
      require_close(r.ate_t.rmse, block["ate_t_rmse"].num(), c.tol, "ate_t_rmse");
      require_close(r.ate_r_deg.rmse, block["ate_r_deg_rmse"].num(), c.tol, "ate_r_deg_rmse");
      require_close(r.ate_r_deg.mean, block["ate_r_deg_mean"].num(), c.tol, "ate_r_deg_mean");
      require_close(r.scale, block["scale"].num(), c.tol, "scale");
      const auto& lengths = block["subtraj_lengths"].items();
      REQUIRE(r.relative.size() == lengths.size());
      for (std::size_t k = 0; k < lengths.size(); ++k) {
        INFO("sub-trajectory length " << lengths[k].num());
        REQUIRE(r.relative[k].length == Approx(lengths[k].num()).epsilon(1e-12));
        require_close(r.relative[k].trans.median, block["rel_trans_median"].items()[k].num(), c.tol, "rel_trans_median");
        require_close(r.relative[k].rot_deg.median, block["rel_rot_deg_median"].items()[k].num(), c.tol,
                      "rel_rot_deg_median");
      }
    }
  }
  REQUIRE(blocks >= 10);
}

TEST_CASE("the independent Python reference is reproduced with each association", "[eval][reference]") {
  FLOWSLAM_REQUIRE_DATA(dir, "trajectories");
  const Json refs = flowslam::testing::read_json_file((dir / "reference_values.json").string());
  for (const char* id : kCases) {
    const Case c = load_case(dir, refs, id);
    const Json ind = refs[id]["independent_ref_python"];
    for (const auto& [prefix, assoc] : {std::pair{std::string("evo0.01_"), AssociationMethod::evo},
                                        std::pair{std::string("rpg0.02_"), AssociationMethod::rpg},
                                        std::pair{std::string("index_"), AssociationMethod::row}}) {
      if (!ind.has(prefix + "n")) continue;
      for (const auto& [mode, method, n] : {std::tuple{std::string("se3"), AlignmentMethod::se3, -1L},
                                            std::tuple{std::string("sim3"), AlignmentMethod::sim3, -1L},
                                            std::tuple{std::string("sim3_first100"), AlignmentMethod::sim3, 100L}}) {
        if (!ind.has(prefix + mode + "_ate_t_rmse")) continue;
        const EvaluationReport r = evaluate_trajectory(c.gt, c.est, config_for(assoc, method, n));
        INFO(c.id << " " << prefix << mode);
        // V102 with rpg pairing: the Python reference paired on ns / 1e9, the rpg tool on text seconds; the two
        // disagree by 1.7e-4 in the first-100 ATE_R, and flowslam matches the rpg tool (asserted above at 1e-4).
        const double tol = c.id == "evo/V102" && assoc == AssociationMethod::rpg ? 2e-4 : c.tol;
        REQUIRE(r.n_matched == static_cast<std::size_t>(ind[prefix + "n"].num()));
        require_close(r.ate_t.rmse, ind[prefix + mode + "_ate_t_rmse"].num(), tol, "ate_t_rmse");
        require_close(r.ate_r_deg.rmse, ind[prefix + mode + "_ate_r_deg_rmse"].num(), tol, "ate_r_deg_rmse");
        require_close(r.scale, ind[prefix + mode + "_scale"].num(), tol, "scale");
      }
    }
    // Pair counts on their own.
    if (c.stamped) {
      REQUIRE(associate_evo(c.est.seconds(), c.gt.seconds()).size() ==
              static_cast<std::size_t>(refs[id]["n_matched_evo_maxdiff_0.01s"].num()));
      REQUIRE(associate_rpg(c.est.seconds(), c.gt.seconds()).size() ==
              static_cast<std::size_t>(refs[id]["n_matched_rpg_maxdiff_0.02s"].num()));
    }
  }
}

TEST_CASE("the TartanAir tool's scale formula and official ATE are reproduced", "[eval][reference]") {
  FLOWSLAM_REQUIRE_DATA(dir, "trajectories");
  const Json refs = flowslam::testing::read_json_file((dir / "reference_values.json").string());
  for (const char* id : kCases) {
    const Case c = load_case(dir, refs, id);
    const Json t = refs[id]["tartanair_tools_841584a_ate_scale_formula"];
    const AssociationMethod assoc = c.stamped ? AssociationMethod::evo : AssociationMethod::row;
    const EvaluationReport r =
        evaluate_trajectory(c.gt, c.est, config_for(assoc, AlignmentMethod::tartanair_sim3, -1));
    INFO(c.id);
    require_close(r.ate_t.rmse, t["tartan_ate_scale"].num(), c.tol, "tartan_ate_scale");
    require_close(r.scale, t["tartan_scale"].num(), c.tol, "tartan_scale");
    const EvaluationReport u = evaluate_trajectory(c.gt, c.est, config_for(assoc, AlignmentMethod::sim3, -1));
    require_close(u.ate_t.rmse, t["umeyama_sim3_ate"].num(), c.tol, "umeyama_sim3_ate");
    require_close(r.ate_t.rmse / u.ate_t.rmse, t["ratio"].num(), c.tol, "ratio");
    REQUIRE(r.ate_t.rmse >= u.ate_t.rmse);  // TartanAir ATE ≥ Umeyama ATE (Cauchy–Schwarz)
  }
  const Json official = refs["tartanair/sample"]["tartanair_tools_official_entrypoint"];
  const Case c = load_case(dir, refs, "tartanair/sample");
  const auto with_scale = evaluate_trajectory(c.gt, c.est, config_for(AssociationMethod::row, AlignmentMethod::tartanair_sim3, -1));
  const auto no_scale = evaluate_trajectory(c.gt, c.est, config_for(AssociationMethod::row, AlignmentMethod::se3, -1));
  require_close(with_scale.ate_t.rmse, official["tartanair/sample_official_seed0"]["ate_score"].num(), 1e-6, "ate_score");
  require_close(no_scale.ate_t.rmse, official["tartanair/sample_official_noscale"]["ate_score"].num(), 1e-6,
                "ate_score without scale");
  // The KITTI score (the random-pair RPE is not reproducible: the tool samples unseeded pairs).
  const Json kitti = official["tartanair/sample_official_seed0"]["kitti_score_rot_deg_per_m_trans_ratio"];
  const TartanAirKittiScore k = tartanair_kitti_score(c.gt.poses, c.est.poses, /*with_scale=*/true);
  require_close(k.rot_deg_per_m, kitti.items()[0].num(), 1e-6, "kitti score rotation [deg/m]");
  require_close(k.trans_ratio, kitti.items()[1].num(), 1e-6, "kitti score translation ratio");
  require_close(k.rescale, 1.076031448628335, 1e-12, "the tool's printed 'Scale, 1.076031448628335'");
}

TEST_CASE("the statistics evo's own repository stores for KITTI 00 are reproduced", "[eval][reference]") {
  FLOWSLAM_REQUIRE_DATA(dir, "trajectories");
  const Json refs = flowslam::testing::read_json_file((dir / "reference_values.json").string());
  const Json stored = refs["_stored_by_evo_repo"];
  for (const auto& [name, stats] : stored.members()) {
    if (!stats.is_object()) continue;
    const bool orb = name.rfind("orb", 0) == 0;
    const Case c = load_case(dir, refs, orb ? "evo/KITTI_00_ORB" : "evo/KITTI_00_SPTAM");
    ErrorStatistics s;
    if (name.find("_ape") != std::string::npos) {
      s = evaluate_trajectory(c.gt, c.est, config_for(AssociationMethod::row, AlignmentMethod::se3, -1)).ate_t;
    } else {
      RpeConfig rc;
      rc.delta = 10;
      rc.unit = RpeDeltaUnit::meters;
      s = compute_statistics(relative_pose_errors(PairedPoses{c.est.poses, c.gt.poses, c.est.file_rotations, c.gt.file_rotations}, rc).trans);
    }
    INFO(name);
    require_close(s.rmse, stats["rmse"].num(), 1e-6, "rmse");
    require_close(s.mean, stats["mean"].num(), 1e-6, "mean");
    require_close(s.median, stats["median"].num(), 1e-6, "median");
    require_close(s.std, stats["std"].num(), 1e-6, "std");
    require_close(s.min, stats["min"].num(), 1e-6, "min");
    require_close(s.max, stats["max"].num(), 1e-6, "max");
    require_close(s.rmse * s.rmse * static_cast<double>(s.n), stats["sse"].num(), 1e-6, "sse");
  }
}

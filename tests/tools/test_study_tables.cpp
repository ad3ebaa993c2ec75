// SPDX-License-Identifier: BSD-3-Clause
// flowslam_study's table logic on hand-made runs: the '-' rule, the gap rule, averaging, markdown, JSON, resume.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "../../tools/flowslam_study/study_tables.hpp"

namespace {

using flowslam::TimestampNs;
namespace study = flowslam_study;

constexpr TimestampNs kStep = 100'000'000;  // 10 Hz

/// n stamps at 10 Hz; frames from `gap_at` on are `dropped` frames later (a dropped-frame gap).
std::vector<TimestampNs> stamps(std::size_t n, std::size_t gap_at = 0, int dropped = 0) {
  std::vector<TimestampNs> t;
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<TimestampNs>(i) + (gap_at > 0 && i >= gap_at ? dropped : 0);
    t.push_back(1'000'000'000 + k * kStep);
  }
  return t;
}

/// A ground truth along a curved, climbing path (non-degenerate for Sim(3) alignment).
flowslam::Trajectory ground_truth_path(const std::vector<TimestampNs>& t) {
  flowslam::Trajectory gt;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double a = 0.05 * static_cast<double>(i);
    const flowslam::Vec3d p(3.0 * std::cos(a), 0.1 * static_cast<double>(i), 3.0 * std::sin(a));
    const flowslam::SO3d R = flowslam::SO3d::exp(flowslam::Vec3d(0.0, a, 0.02 * std::sin(3.0 * a)));
    gt.stamps_ns.push_back(t[i]);
    gt.poses.push_back(flowslam::SE3d(R, p));
  }
  return gt;
}

/// The frames of `gt` listed in `keep`, as a monocular estimate: another world frame, scale 0.5.
flowslam::Trajectory estimate_of(const flowslam::Trajectory& gt, const std::vector<std::size_t>& keep) {
  const flowslam::SO3d R = flowslam::SO3d::exp(flowslam::Vec3d(0.3, -0.2, 0.9));
  const flowslam::Vec3d t(1.0, -2.0, 0.5);
  flowslam::Trajectory est;
  for (const std::size_t i : keep) {
    const flowslam::SE3d& T = gt.poses[i];
    est.stamps_ns.push_back(gt.stamps_ns[i]);
    est.poses.push_back(flowslam::SE3d(R * T.so3(), 0.5 * (R * T.translation()) + t));
  }
  return est;
}

std::vector<std::size_t> range(std::size_t b, std::size_t e, std::vector<std::size_t> skip = {}) {
  std::vector<std::size_t> v;
  for (std::size_t i = b; i < e; ++i)
    if (std::find(skip.begin(), skip.end(), i) == skip.end()) v.push_back(i);
  return v;
}

/// A RunSummary as run_sequence leaves it: rows with stamps, the largest map's trajectory, the init frame.
flowslam::RunSummary summary_of(const std::vector<TimestampNs>& t, const flowslam::Trajectory& est,
                                std::optional<std::int64_t> init) {
  flowslam::RunSummary s;
  s.frames = t.size();
  for (std::size_t i = 0; i < t.size(); ++i) {
    flowslam::FrameRow row;
    row.index = i;
    row.stamp = t[i];
    s.rows.push_back(row);
  }
  s.trajectory = est;
  s.tracked_frames = est.size();
  s.init_frame = init;
  s.maps = 1;
  s.mean_ms_per_frame = 20.0;
  return s;
}

study::RunRecord record(const std::string& seq, const std::string& preset, int run, bool complete,
                        std::optional<double> ate_t, double ms = 10.0) {
  study::RunRecord r;
  r.sequence = seq;
  r.preset = preset;
  r.flow = preset == "orbslam3" ? "" : "dis";
  r.run = run;
  r.frames = 100;
  r.complete = complete;
  r.ate_t = ate_t;
  r.ate_r_deg = ate_t ? std::optional<double>(10.0 * *ate_t) : std::nullopt;
  r.ate_r_fitted_deg = ate_t ? std::optional<double>(5.0 * *ate_t) : std::nullopt;
  r.mean_ms_per_frame = ms;
  return r;
}

}  // namespace

TEST_CASE("a dropped-frame gap is a step above 1.5x the median step", "[study]") {
  CHECK_FALSE(study::find_frame_gap(stamps(50)).has_value());
  CHECK(study::find_frame_gap(stamps(50, 30, 3)) == std::optional<std::size_t>(30));
  CHECK(study::find_frame_gap(stamps(50, 10, 1)) == std::optional<std::size_t>(10));  // one frame missing
  std::vector<TimestampNs> jitter = stamps(50);
  for (std::size_t i = 1; i < jitter.size(); i += 2) jitter[i] += kStep / 5;  // ±20 % jitter: not a gap
  CHECK_FALSE(study::find_frame_gap(jitter).has_value());
  CHECK_FALSE(study::find_frame_gap(stamps(2)).has_value());
}

TEST_CASE("the '-' rule: every frame from the initialization on tracked in the largest map", "[study]") {
  const auto t = stamps(40);
  const auto gt = ground_truth_path(t);
  SECTION("all frames from init on: complete") {
    const auto c = study::judge_completion(t, estimate_of(gt, range(1, 40)), 3);
    CHECK(c.complete);
    CHECK_FALSE(c.truncated);
    CHECK(c.scored_frames == 40);
    CHECK(c.untracked_after_init == 0);
    CHECK_FALSE(c.first_untracked.has_value());
  }
  SECTION("frames before the initialization frame do not count") {
    CHECK(study::judge_completion(t, estimate_of(gt, range(5, 40)), 5).complete);
  }
  SECTION("one frame lost after init: '-'") {
    const auto c = study::judge_completion(t, estimate_of(gt, range(3, 40, {20})), 3);
    CHECK_FALSE(c.complete);
    CHECK(c.untracked_after_init == 1);
    CHECK(c.first_untracked == std::optional<std::size_t>(20));
  }
  SECTION("lost at the end: '-'") {
    const auto c = study::judge_completion(t, estimate_of(gt, range(3, 37)), 3);
    CHECK_FALSE(c.complete);
    CHECK(c.untracked_after_init == 3);
    CHECK(c.first_untracked == std::optional<std::size_t>(37));
  }
  SECTION("never initialized: '-'") {
    const auto c = study::judge_completion(t, flowslam::Trajectory{}, std::nullopt);
    CHECK_FALSE(c.complete);
    CHECK(c.untracked_after_init == 40);
  }
}

TEST_CASE("the gap rule: scored on the frames before a dropped-frame gap", "[study]") {
  const auto t = stamps(60, 40, 3);
  const auto gt = ground_truth_path(t);
  SECTION("lost at the gap: complete*, scored on [0, gap)") {
    const auto c = study::judge_completion(t, estimate_of(gt, range(2, 40)), 2);
    CHECK(c.complete);
    CHECK(c.truncated);
    CHECK(c.gap_frame == std::optional<std::size_t>(40));
    CHECK(c.scored_frames == 40);
  }
  SECTION("lost before the gap: '-'") {
    const auto c = study::judge_completion(t, estimate_of(gt, range(2, 35)), 2);
    CHECK_FALSE(c.complete);
    CHECK(c.untracked_after_init == 5);
  }
  SECTION("tracked through the gap: still scored on the frames before it (as every system is)") {
    const auto c = study::judge_completion(t, estimate_of(gt, range(2, 60)), 2);
    CHECK(c.complete);
    CHECK(c.truncated);
    CHECK(c.scored_frames == 40);
  }
  SECTION("initialized after the gap: '-'") {
    CHECK_FALSE(study::judge_completion(t, estimate_of(gt, range(45, 60)), 45).complete);
  }
}

TEST_CASE("make_record scores a RunSummary on its scored frames only", "[study]") {
  const auto t = stamps(60, 40, 3);
  const auto gt = ground_truth_path(t);
  flowslam::Trajectory est = estimate_of(gt, range(2, 60));
  // Wreck the frames after the gap: they must not enter the ATE.
  for (std::size_t k = 0; k < est.size(); ++k) {
    if (est.stamps_ns[k] >= t[40]) est.poses[k] = flowslam::SE3d(est.poses[k].so3(), flowslam::Vec3d(50.0, 0.0, 0.0));
  }
  study::RunRecord meta;
  meta.sequence = "indoor_45_medium";
  meta.preset = "orbslam3-of-u";
  meta.flow = "dis";
  const study::RunRecord r = study::make_record(summary_of(t, est, 2), gt, meta);
  CHECK(r.sequence == "indoor_45_medium");
  CHECK(r.label() == "orbslam3-of-u (dis)");
  CHECK(r.complete);
  CHECK(r.truncated);
  CHECK(r.gap_frame == 40);
  CHECK(r.scored_frames == 40);
  CHECK(r.init_frame == 2);
  CHECK(r.frames == 60);
  CHECK(r.ate_pairs == 38);
  REQUIRE(r.ate_t.has_value());
  CHECK(*r.ate_t < 1e-9);
  CHECK(*r.ate_r_deg < 1e-6);
  CHECK(*r.ate_r_fitted_deg < 1e-6);
  CHECK(*r.scale == Approx(2.0).epsilon(1e-9));
  CHECK(r.mean_ms_per_frame == 20.0);

  SECTION("without the gap every frame is scored, the wrecked ones too") {
    const auto t2 = stamps(60);
    const auto gt2 = ground_truth_path(t2);
    flowslam::Trajectory est2 = estimate_of(gt2, range(2, 60));
    est2.poses.back() = flowslam::SE3d(est2.poses.back().so3(), flowslam::Vec3d(50.0, 0.0, 0.0));
    const study::RunRecord r2 = study::make_record(summary_of(t2, est2, 2), gt2, meta);
    CHECK(r2.complete);
    CHECK_FALSE(r2.truncated);
    CHECK(r2.scored_frames == 60);
    REQUIRE(r2.ate_t.has_value());
    CHECK(*r2.ate_t > 1.0);
  }
  SECTION("no ground truth: complete, no ATE") {
    const study::RunRecord r3 = study::make_record(summary_of(t, est, 2), flowslam::Trajectory{}, meta);
    CHECK(r3.complete);
    CHECK_FALSE(r3.ate_t.has_value());
  }
}

TEST_CASE("a cell averages its runs and is '-' when any run is incomplete", "[study]") {
  const study::Cell c = study::aggregate({record("s", "orbslam3", 0, true, 0.1, 10.0),
                                          record("s", "orbslam3", 1, true, 0.2, 20.0),
                                          record("s", "orbslam3", 2, true, 0.3, 60.0)});
  CHECK(c.runs == 3);
  CHECK(c.complete);
  CHECK(*c.ate_t == Approx(0.2));
  CHECK(*c.ate_t_sem == Approx(0.1 / std::sqrt(3.0)));  // sample sd 0.1 over 3 runs
  CHECK(*c.ate_r_deg == Approx(2.0));
  CHECK(*c.ate_r_fitted_deg == Approx(1.0));
  CHECK(*c.ms_per_frame == Approx(30.0));
  const study::StudyTables tc = study::build_tables({record("s", "orbslam3", 0, true, 0.1, 10.0),
                                                     record("s", "orbslam3", 1, true, 0.2, 20.0),
                                                     record("s", "orbslam3", 2, true, 0.3, 60.0)},
                                                    {"s"}, {"orbslam3"});
  study::StudyInfo three;
  three.runs = 3;
  const std::string md = study::tables_markdown(tc, three);
  CHECK_THAT(md, Catch::Contains("| s | 0.2000 ± 0.0577 / 2.00 (1.00) |"));
  CHECK_THAT(md, Catch::Contains("ATE_T ± the standard error of its mean"));
  CHECK_THAT(study::tables_json(tc, three), Catch::Contains("\"ate_t\": 0.2") && Catch::Contains("\"ate_t_sem\": 0.0577"));
  CHECK_FALSE(study::aggregate({record("s", "orbslam3", 0, true, 0.1, 10.0)}).ate_t_sem.has_value());

  const study::Cell d = study::aggregate({record("s", "orbslam3", 0, true, 0.1, 10.0),
                                          record("s", "orbslam3", 1, false, 0.9, 30.0)});
  CHECK_FALSE(d.complete);
  CHECK(d.incomplete_runs == 1);
  CHECK_FALSE(d.ate_t.has_value());
  CHECK(*d.ms_per_frame == Approx(20.0));  // the time counts whether or not the run completed

  const study::Cell e = study::aggregate({});
  CHECK(e.runs == 0);
  CHECK_FALSE(e.complete);
}

TEST_CASE("averages: over all sequences ('-' unless all completed) and over those every system completed", "[study]") {
  const std::vector<study::RunRecord> recs = {
      record("a", "orbslam3", 0, true, 0.10),      record("a", "orbslam3-of-u", 0, true, 0.20),
      record("b", "orbslam3", 0, false, 5.0),      record("b", "orbslam3-of-u", 0, true, 0.40),
      record("c", "orbslam3", 0, true, 0.30),      record("c", "orbslam3-of-u", 0, true, 0.60),
  };
  const study::StudyTables t =
      study::build_tables(recs, {"a", "b", "c", "d"}, {"orbslam3", "orbslam3-of-u (dis)"});
  CHECK(t.common_sequences == std::vector<std::string>{"a", "c"});
  // Sequence d was not run: no system has it, so no all-sequence average exists yet.
  CHECK_FALSE(t.average_all.at("orbslam3").ate_t.has_value());
  CHECK_FALSE(t.average_all.at("orbslam3-of-u (dis)").ate_t.has_value());
  CHECK(*t.average_common.at("orbslam3").ate_t == Approx(0.20));
  CHECK(*t.average_common.at("orbslam3-of-u (dis)").ate_t == Approx(0.40));
  CHECK(*t.average_common.at("orbslam3-of-u (dis)").ate_r_deg == Approx(4.0));
  CHECK(t.average_common.at("orbslam3").sequences == 2);

  const study::StudyTables t3 = study::build_tables(recs, {"a", "b", "c"}, {"orbslam3", "orbslam3-of-u (dis)"});
  CHECK_FALSE(t3.average_all.at("orbslam3").ate_t.has_value());  // '-' on b
  CHECK(*t3.average_all.at("orbslam3-of-u (dis)").ate_t == Approx(0.40));
  CHECK(t3.average_all.at("orbslam3-of-u (dis)").sequences == 3);

  SECTION("markdown") {
    study::StudyInfo info;
    info.title = "test study";
    info.command = "flowslam_study --suite x";
    const std::string md = study::tables_markdown(t, info);
    CHECK_THAT(md, Catch::Contains("# test study"));
    CHECK_THAT(md, Catch::Contains("flowslam_study --suite x"));
    CHECK_THAT(md, Catch::Contains("| Sequence | orbslam3 | orbslam3-of-u (dis) |\n|---|---|---|\n"));
    CHECK_THAT(md, Catch::Contains("| a | 0.1000 / 1.00 (0.50) | 0.2000 / 2.00 (1.00) |"));
    CHECK_THAT(md, Catch::Contains("| b | - | 0.4000 / 4.00 (2.00) |"));
    CHECK_THAT(md, Catch::Contains("| d | … | … |"));
    CHECK_THAT(md, Catch::Contains("| **Average** (all 4) | - | - |"));
    const std::string none = study::tables_markdown(study::build_tables(recs, {"b"}, {"orbslam3"}), info);
    CHECK_THAT(none, Catch::Contains("| **Average** (the 0 every system completed) | - |"));
    CHECK_THAT(md, Catch::Contains("| **Average** (the 2 every system completed) | 0.2000 / 2.00 (1.00) | "
                                   "0.4000 / 4.00 (2.00) |"));
    CHECK_THAT(md, Catch::Contains("| a | 10.0 | 10.0 |"));  // Table III
    CHECK_THAT(md, Catch::Contains("| **Mean** | 10.0 | 10.0 |"));
    CHECK_THAT(md, !Catch::Contains("Runs by build"));  // no record names its build (flowslam_demo)
  }
  SECTION("a truncated cell carries the paper's '*'") {
    std::vector<study::RunRecord> r2 = recs;
    r2[1].truncated = true;
    r2[0].build = "A";
    r2[1].build = "B";
    const std::string md = study::tables_markdown(study::build_tables(r2, {"a"}, {"orbslam3", "orbslam3-of-u (dis)"}),
                                                  study::StudyInfo{});
    CHECK_THAT(md, Catch::Contains("| a | 0.1000 / 1.00 (0.50) | 0.2000 / 2.00 (1.00)* |"));
    CHECK_THAT(md, Catch::Contains("A (1 run); B (1 run); unrecorded (4 runs); **mixed builds"));
  }
  SECTION("JSON") {
    const std::string js = study::tables_json(t3, study::StudyInfo{});
    CHECK_THAT(js, Catch::Contains("\"sequences\": [\"a\", \"b\", \"c\"]"));
    CHECK_THAT(js, Catch::Contains("{\"sequence\": \"b\", \"system\": \"orbslam3\", \"runs\": 1, \"complete\": false"));
    CHECK_THAT(js, Catch::Contains("\"common_sequences\": [\"a\", \"c\"]"));
    CHECK_THAT(js, Catch::Contains("\"orbslam3\": {\"sequences\": 3, \"ate_t\": null"));
  }
}

TEST_CASE("records round-trip through JSON, and a study skips the runs it already recorded", "[study]") {
  study::RunRecord r = record("hard_\"00\"", "orbslam3-of-u", 2, true, 0.123456789, 47.5);
  r.mode = "threaded-realtime";
  r.init_frame = 7;
  r.first_untracked = 40;
  r.gap_frame = 150;
  r.scored_frames = 150;
  r.truncated = true;
  r.maps = 2;
  r.scale = std::nullopt;
  r.wall_s = 12.5;
  r.build = "Dec 14 2026 06:30:00";
  const study::RunRecord back = study::parse_record(study::record_json(r));
  CHECK(back.sequence == r.sequence);
  CHECK(back.label() == "orbslam3-of-u (dis)");
  CHECK(back.mode == "threaded-realtime");
  CHECK(back.run == 2);
  CHECK(back.init_frame == 7);
  CHECK(back.gap_frame == 150);
  CHECK(back.first_untracked == 40);
  CHECK(back.truncated);
  CHECK(back.complete);
  CHECK(back.maps == 2);
  CHECK(*back.ate_t == Approx(0.123456789).epsilon(1e-9));
  CHECK_FALSE(back.scale.has_value());
  CHECK(back.mean_ms_per_frame == Approx(47.5));
  CHECK(back.wall_s == Approx(12.5));
  CHECK(back.build == "Dec 14 2026 06:30:00");
  CHECK_THROWS_AS(study::parse_record("{\"sequence\": \"x\"}"), flowslam::Error);
  {
    // Records written before first_untracked existed still parse (the study resumes from them).
    std::string old = study::record_json(r);
    const auto k = old.find("  \"first_untracked\"");
    REQUIRE(k != std::string::npos);
    old.erase(k, old.find('\n', k) - k + 1);
    const study::RunRecord o = study::parse_record(old);
    CHECK(o.first_untracked == -1);
    std::string older = study::record_json(r);
    const auto kb = older.find(",\n  \"build\"");
    REQUIRE(kb != std::string::npos);
    older.erase(kb, older.find('\n', kb + 2) - kb);
    CHECK(study::parse_record(older).build.empty());
    CHECK(o.gap_frame == 150);
  }
  CHECK_THROWS_AS(study::parse_record("not json"), flowslam::Error);

  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("flowslam_test_study_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  const std::filesystem::path path = study::record_path(dir, r);
  CHECK(path == dir / "runs" / "hard_\"00\"" / "orbslam3-of-u_dis" / "threaded-realtime_run2.json");
  CHECK_FALSE(study::load_checkpoint(path, 100).has_value());  // nothing there: run it
  study::write_file_atomically(path, study::record_json(r));
  CHECK_FALSE(std::filesystem::exists(path.string() + ".tmp"));
  const auto done = study::load_checkpoint(path, 100);
  REQUIRE(done.has_value());  // recorded: skip it
  CHECK(*done->ate_t == Approx(*r.ate_t));
  CHECK_FALSE(study::load_checkpoint(path, 300).has_value());  // recorded over other frames: run again
  {
    std::ofstream cut(path);
    cut << study::record_json(r).substr(0, 40);  // a record cut short: run again
  }
  CHECK_FALSE(study::load_checkpoint(path, 100).has_value());
  std::filesystem::remove_all(dir);
}

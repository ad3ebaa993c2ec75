// SPDX-License-Identifier: BSD-3-Clause
// flowslam_study: run records, the '-' rule, the paper's Tables I–III as markdown and JSON (shared with flowslam_demo).
//
// The paper's protocol (Cioffi & Scaramuzza, §IV and Tables I–III): ATE_T / ATE_R after a Sim(3) Umeyama alignment
// over every tracked frame, averaged over the runs; '-' where a system "failed to maintain tracking for the entire
// sequence"; '*' where, because of a dropped-frame gap, the metric covers only the frames before it (UZH-FPV In.45.9
// and In.45.14, scored on their first 76 % and 84 %); Table III the mean time per frame from image loading to pose
// output. docs/study.md states the rules these functions implement.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/eval/evaluate.hpp"
#include "flowslam/io/trajectory.hpp"
#include "flowslam/pipeline/runner.hpp"

namespace flowslam_study {

/// A step longer than this × the median frame step is a dropped-frame gap (one missing frame doubles the step; the
/// jitter of real camera stamps stays far below 1.5×).
inline constexpr double kGapFactor = 1.5;

/// One run as the tables need it. Its JSON (record_json) is also the study's checkpoint: a run whose record exists
/// is not run again.
struct RunRecord {
  std::string sequence;
  std::string preset;               ///< "orbslam3", "orbslam3-of", "orbslam3-of-u"
  std::string flow;                 ///< flow network of the -of presets ("flowgru", "dis"); empty for orbslam3
  std::string mode = "sequential";  ///< "sequential", "threaded" or "threaded-realtime"
  int run = 0;                      ///< 0-based index among the runs of its cell
  std::size_t frames = 0;           ///< frames fed to the system
  std::int64_t init_frame = -1;     ///< frame at which the map was initialized; -1: never
  std::int64_t gap_frame = -1;      ///< first frame after the dropped-frame gap (find_frame_gap); -1: none
  std::size_t scored_frames = 0;    ///< frames [0, scored_frames) are scored: all, or those before the gap
  std::size_t untracked_after_init = 0;  ///< frames in [init_frame, scored_frames) without a pose in the largest map
  std::int64_t first_untracked = -1;     ///< the first of them; -1: none
  bool complete = false;            ///< tracked "the whole sequence" (judge_completion)
  bool truncated = false;           ///< scored on the frames before a dropped-frame gap only (the paper's '*')
  std::size_t tracked_frames = 0;   ///< frames with state OK, in any map
  std::size_t keyframes = 0;
  std::size_t map_points = 0;
  int maps = 0;
  int relocalizations = 0;
  int loops_closed = 0;
  std::optional<double> ate_t;             ///< [m] Sim(3)-aligned, over the scored frames tracked in the largest map
  std::optional<double> ate_r_deg;         ///< the paper's ATE_R (rotation of the position alignment)
  std::optional<double> ate_r_fitted_deg;  ///< ATE_R with the rotation fitted to the orientations (docs/evaluation.md)
  std::optional<double> scale;
  std::size_t ate_pairs = 0;
  double mean_ms_per_frame = 0.0;  ///< image loading + tracking, the paper's Table III quantity
  double mean_tracking_ms = 0.0;
  double mean_mapping_ms_per_keyframe = 0.0;
  double wall_s = 0.0;  ///< wall time of the whole run (rendering excluded)
  /// Which binary made it (flowslam_study's compile time): the library changes under a long study, so the tables
  /// name every build their runs come from.
  std::string build;

  /// The column of the tables: "orbslam3", "orbslam3-of (dis)", ...
  [[nodiscard]] std::string label() const { return flow.empty() ? preset : preset + " (" + flow + ")"; }
};

/// The first frame index i with stamps[i] − stamps[i−1] > kGapFactor × the median step, if any.
[[nodiscard]] inline std::optional<std::size_t> find_frame_gap(const std::vector<flowslam::TimestampNs>& stamps) {
  if (stamps.size() < 3) return std::nullopt;
  std::vector<flowslam::TimestampNs> steps;
  steps.reserve(stamps.size() - 1);
  for (std::size_t i = 1; i < stamps.size(); ++i) steps.push_back(stamps[i] - stamps[i - 1]);
  std::vector<flowslam::TimestampNs> sorted = steps;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
  const double median = static_cast<double>(sorted[sorted.size() / 2]);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    if (static_cast<double>(steps[i]) > kGapFactor * median) return i + 1;
  }
  return std::nullopt;
}

/// Whether a run tracked "the whole sequence".
struct Completion {
  bool complete = false;
  bool truncated = false;
  std::size_t scored_frames = 0;
  std::size_t untracked_after_init = 0;
  std::optional<std::size_t> first_untracked;
  std::optional<std::size_t> gap_frame;
};

/// The '-' rule. The scored frames are [0, n), or [0, gap) when the fed frames contain a dropped-frame gap (the paper
/// scores every system of In.45.9 / In.45.14 on the frames before the gap, whether or not it survived it). A run is
/// complete when it initialized before the end of the scored frames and every scored frame from the initialization
/// frame on has a pose in the largest map: a frame lost, or tracked in another map after a reset, makes it '-'.
/// `frame_stamps`: the stamps of the n frames fed; `largest_map`: the tracked frames of the largest map.
[[nodiscard]] inline Completion judge_completion(const std::vector<flowslam::TimestampNs>& frame_stamps,
                                                 const flowslam::Trajectory& largest_map,
                                                 std::optional<std::int64_t> init_frame) {
  Completion c;
  c.gap_frame = find_frame_gap(frame_stamps);
  c.scored_frames = c.gap_frame.value_or(frame_stamps.size());
  c.truncated = c.gap_frame.has_value();
  std::vector<flowslam::TimestampNs> tracked = largest_map.stamps_ns;
  std::sort(tracked.begin(), tracked.end());
  const std::size_t first = init_frame && *init_frame >= 0 ? static_cast<std::size_t>(*init_frame) : c.scored_frames;
  if (!init_frame || first >= c.scored_frames) {
    c.untracked_after_init = c.scored_frames;
    return c;
  }
  for (std::size_t i = first; i < c.scored_frames; ++i) {
    if (std::binary_search(tracked.begin(), tracked.end(), frame_stamps[i])) continue;
    ++c.untracked_after_init;
    if (!c.first_untracked) c.first_untracked = i;
  }
  c.complete = c.untracked_after_init == 0;
  return c;
}

/// Sim(3) ATE (rpg association on exact stamps, the paper's protocol) of `est` against `gt` over the stamps up to
/// `last_stamp` included; nullopt when fewer than 3 poses or a degenerate alignment.
[[nodiscard]] inline std::optional<flowslam::EvaluationReport> scored_ate(const flowslam::Trajectory& gt,
                                                                        const flowslam::Trajectory& est,
                                                                        flowslam::TimestampNs last_stamp) {
  const auto cut = [last_stamp](const flowslam::Trajectory& t) {
    flowslam::Trajectory out;
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (t.stamps_ns[i] > last_stamp) break;
      out.stamps_ns.push_back(t.stamps_ns[i]);
      out.poses.push_back(t.poses[i]);
    }
    return out;
  };
  const flowslam::Trajectory g = cut(gt), e = cut(est);
  if (g.size() < 3 || e.size() < 3) return std::nullopt;
  flowslam::EvaluationConfig config;
  config.time_arithmetic = flowslam::TimeArithmetic::exact;
  try {
    return flowslam::evaluate_trajectory(g, e, config);
  } catch (const flowslam::Error&) {
    return std::nullopt;
  }
}

/// The record of one run: the '-' rule on its frames, the ATE over its scored frames (when `gt` is not empty).
[[nodiscard]] inline RunRecord make_record(const flowslam::RunSummary& s, const flowslam::Trajectory& gt,
                                           RunRecord meta) {
  RunRecord r = std::move(meta);
  std::vector<flowslam::TimestampNs> stamps;
  stamps.reserve(s.rows.size());
  for (const flowslam::FrameRow& row : s.rows) stamps.push_back(row.stamp);
  const Completion c = judge_completion(stamps, s.trajectory, s.init_frame);
  r.frames = s.frames;
  r.init_frame = s.init_frame.value_or(-1);
  r.gap_frame = c.gap_frame ? static_cast<std::int64_t>(*c.gap_frame) : -1;
  r.scored_frames = c.scored_frames;
  r.untracked_after_init = c.untracked_after_init;
  r.first_untracked = c.first_untracked ? static_cast<std::int64_t>(*c.first_untracked) : -1;
  r.complete = c.complete;
  r.truncated = c.truncated;
  r.tracked_frames = s.tracked_frames;
  r.keyframes = s.keyframes;
  r.map_points = s.map_points;
  r.maps = s.maps;
  r.relocalizations = s.relocalizations;
  r.loops_closed = s.loops_closed;
  r.mean_ms_per_frame = s.mean_ms_per_frame;
  r.mean_tracking_ms = s.mean_tracking_ms;
  r.mean_mapping_ms_per_keyframe = s.mean_mapping_ms_per_keyframe;
  if (!gt.empty() && c.scored_frames > 0) {
    if (const auto ate = scored_ate(gt, s.trajectory, stamps[c.scored_frames - 1])) {
      r.ate_t = ate->ate_t.rmse;
      r.ate_r_deg = ate->ate_r_deg.rmse;
      r.ate_r_fitted_deg = ate->ate_r_fitted_deg.rmse;
      r.scale = ate->scale;
      r.ate_pairs = ate->n_matched;
    }
  }
  return r;
}

// ---- record JSON (flat: one level of "key": number | string | bool | null) ---------------------------------------

namespace detail {

inline std::string quote(const std::string& s) {
  std::string o = "\"";
  for (const char ch : s) {
    if (ch == '"' || ch == '\\') o += '\\';
    if (ch == '\n') {
      o += "\\n";
      continue;
    }
    o += ch;
  }
  return o + "\"";
}

inline std::string number(double v) {
  if (!std::isfinite(v)) return "null";
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

inline std::string number(const std::optional<double>& v) { return v ? number(*v) : "null"; }

/// The flat object's values as text (strings unquoted); throws flowslam::Error on anything else.
inline std::map<std::string, std::optional<std::string>> parse_flat_json(const std::string& text) {
  std::map<std::string, std::optional<std::string>> out;
  std::size_t i = 0;
  const auto skip = [&] {
    while (i < text.size() && (text[i] == ' ' || text[i] == '\n' || text[i] == '\t' || text[i] == '\r')) ++i;
  };
  const auto fail = [&](const std::string& why) -> void {
    throw flowslam::Error("record JSON: " + why + " at character " + std::to_string(i));
  };
  const auto string_at = [&]() {
    if (i >= text.size() || text[i] != '"') fail("expected a string");
    std::string s;
    for (++i; i < text.size() && text[i] != '"'; ++i) {
      if (text[i] == '\\' && i + 1 < text.size()) {
        ++i;
        s += text[i] == 'n' ? '\n' : text[i];
      } else {
        s += text[i];
      }
    }
    if (i >= text.size()) fail("unterminated string");
    ++i;
    return s;
  };
  skip();
  if (i >= text.size() || text[i] != '{') fail("expected '{'");
  ++i;
  skip();
  if (i < text.size() && text[i] == '}') return out;
  while (true) {
    skip();
    const std::string key = string_at();
    skip();
    if (i >= text.size() || text[i] != ':') fail("expected ':'");
    ++i;
    skip();
    if (i < text.size() && text[i] == '"') {
      out[key] = string_at();
    } else {
      const std::size_t b = i;
      while (i < text.size() && text[i] != ',' && text[i] != '}' && text[i] != '\n' && text[i] != ' ') ++i;
      const std::string v = text.substr(b, i - b);
      if (v.empty()) fail("expected a value");
      if (v == "null") out[key] = std::nullopt;
      else out[key] = v;
    }
    skip();
    if (i < text.size() && text[i] == ',') {
      ++i;
      continue;
    }
    if (i < text.size() && text[i] == '}') return out;
    fail("expected ',' or '}'");
  }
}

}  // namespace detail

/// The record as a flat JSON object.
[[nodiscard]] inline std::string record_json(const RunRecord& r) {
  using detail::number;
  using detail::quote;
  std::ostringstream o;
  o << "{\n  \"sequence\": " << quote(r.sequence) << ",\n  \"preset\": " << quote(r.preset)
    << ",\n  \"flow\": " << quote(r.flow) << ",\n  \"mode\": " << quote(r.mode) << ",\n  \"run\": " << r.run
    << ",\n  \"frames\": " << r.frames << ",\n  \"init_frame\": " << r.init_frame << ",\n  \"gap_frame\": "
    << r.gap_frame << ",\n  \"scored_frames\": " << r.scored_frames << ",\n  \"untracked_after_init\": "
    << r.untracked_after_init << ",\n  \"first_untracked\": " << r.first_untracked
    << ",\n  \"complete\": " << (r.complete ? "true" : "false") << ",\n  \"truncated\": "
    << (r.truncated ? "true" : "false") << ",\n  \"tracked_frames\": " << r.tracked_frames << ",\n  \"keyframes\": "
    << r.keyframes << ",\n  \"map_points\": " << r.map_points << ",\n  \"maps\": " << r.maps
    << ",\n  \"relocalizations\": " << r.relocalizations << ",\n  \"loops_closed\": " << r.loops_closed
    << ",\n  \"ate_t\": " << number(r.ate_t) << ",\n  \"ate_r_deg\": " << number(r.ate_r_deg)
    << ",\n  \"ate_r_fitted_deg\": " << number(r.ate_r_fitted_deg) << ",\n  \"scale\": " << number(r.scale)
    << ",\n  \"ate_pairs\": " << r.ate_pairs << ",\n  \"mean_ms_per_frame\": " << number(r.mean_ms_per_frame)
    << ",\n  \"mean_tracking_ms\": " << number(r.mean_tracking_ms) << ",\n  \"mean_mapping_ms_per_keyframe\": "
    << number(r.mean_mapping_ms_per_keyframe) << ",\n  \"wall_s\": " << number(r.wall_s)
    << ",\n  \"build\": " << quote(r.build) << "\n}\n";
  return o.str();
}

/// Parses record_json's output; throws flowslam::Error on a malformed record or a missing key.
[[nodiscard]] inline RunRecord parse_record(const std::string& text) {
  const auto kv = detail::parse_flat_json(text);
  const auto raw = [&](const char* key) -> const std::optional<std::string>& {
    const auto it = kv.find(key);
    if (it == kv.end()) throw flowslam::Error(std::string("record JSON: no key '") + key + "'");
    return it->second;
  };
  const auto str = [&](const char* key) { return raw(key).value_or(""); };
  const auto opt = [&](const char* key) -> std::optional<double> {
    const auto& v = raw(key);
    return v ? std::optional<double>(std::stod(*v)) : std::nullopt;
  };
  const auto num = [&](const char* key) { return opt(key).value_or(std::numeric_limits<double>::quiet_NaN()); };
  const auto integer = [&](const char* key) -> std::int64_t {
    const auto& v = raw(key);
    if (!v) throw flowslam::Error(std::string("record JSON: '") + key + "' is null");
    return std::stoll(*v);
  };
  const auto count = [&](const char* key) { return static_cast<std::size_t>(integer(key)); };
  const auto boolean = [&](const char* key) {
    const std::string v = raw(key).value_or("");
    if (v != "true" && v != "false") throw flowslam::Error(std::string("record JSON: '") + key + "' is not a bool");
    return v == "true";
  };
  RunRecord r;
  r.sequence = str("sequence");
  r.preset = str("preset");
  r.flow = str("flow");
  r.mode = str("mode");
  r.run = static_cast<int>(integer("run"));
  r.frames = count("frames");
  r.init_frame = integer("init_frame");
  r.gap_frame = integer("gap_frame");
  r.scored_frames = count("scored_frames");
  r.untracked_after_init = count("untracked_after_init");
  r.first_untracked = kv.count("first_untracked") > 0 ? integer("first_untracked") : -1;  // added later: optional
  r.complete = boolean("complete");
  r.truncated = boolean("truncated");
  r.tracked_frames = count("tracked_frames");
  r.keyframes = count("keyframes");
  r.map_points = count("map_points");
  r.maps = static_cast<int>(integer("maps"));
  r.relocalizations = static_cast<int>(integer("relocalizations"));
  r.loops_closed = static_cast<int>(integer("loops_closed"));
  r.ate_t = opt("ate_t");
  r.ate_r_deg = opt("ate_r_deg");
  r.ate_r_fitted_deg = opt("ate_r_fitted_deg");
  r.scale = opt("scale");
  r.ate_pairs = count("ate_pairs");
  r.mean_ms_per_frame = num("mean_ms_per_frame");
  r.mean_tracking_ms = num("mean_tracking_ms");
  r.mean_mapping_ms_per_keyframe = num("mean_mapping_ms_per_keyframe");
  r.wall_s = num("wall_s");
  if (const auto it = kv.find("build"); it != kv.end()) r.build = it->second.value_or("");  // added later: optional
  return r;
}

/// Where a run's record lives under the study folder: runs/<sequence>/<label>/<mode>_run<k>.json, the label's
/// " (flow)" written "_flow".
[[nodiscard]] inline std::filesystem::path record_path(const std::filesystem::path& study_dir, const RunRecord& r) {
  const std::string column = r.flow.empty() ? r.preset : r.preset + "_" + r.flow;
  return study_dir / "runs" / r.sequence / column / (r.mode + "_run" + std::to_string(r.run) + ".json");
}

/// The checkpoint: the record at `path` when it exists, parses and was made over `frames` frames (a study re-run
/// with another --max-frames runs again); nullopt otherwise.
[[nodiscard]] inline std::optional<RunRecord> load_checkpoint(const std::filesystem::path& path, std::size_t frames) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return std::nullopt;
  std::ifstream f(path);
  std::stringstream text;
  text << f.rdbuf();
  try {
    RunRecord r = parse_record(text.str());
    if (r.frames != frames) return std::nullopt;
    return r;
  } catch (const std::exception&) {
    return std::nullopt;  // a record cut short by a kill: run again
  }
}

/// Writes `text` to `path` through a temporary file and a rename, so that a killed study leaves no half record.
inline void write_file_atomically(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream f(tmp);
    if (!f) throw flowslam::Error("cannot write '" + tmp.string() + "'");
    f << text;
    if (!f) throw flowslam::Error("error while writing '" + tmp.string() + "'");
  }
  std::filesystem::rename(tmp, path);
}

// ---- the tables --------------------------------------------------------------------------------------------------

/// One (sequence, system) entry of Tables I–III: the mean over its runs.
struct Cell {
  std::size_t runs = 0;       ///< 0: not run (yet)
  bool complete = false;      ///< every run complete
  bool truncated = false;     ///< scored before a dropped-frame gap
  std::optional<double> ate_t, ate_r_deg, ate_r_fitted_deg;  ///< means over the runs; set only when complete
  /// The standard error of ate_t's mean (sample standard deviation / √runs); set when complete over ≥ 2 runs.
  std::optional<double> ate_t_sem;
  std::optional<double> ms_per_frame;                        ///< mean over the runs, complete or not
  std::size_t incomplete_runs = 0;
};

/// The mean of a value over the runs, nullopt when any run lacks it.
[[nodiscard]] inline std::optional<double> mean_of(const std::vector<std::optional<double>>& v) {
  if (v.empty()) return std::nullopt;
  double sum = 0.0;
  for (const auto& x : v) {
    if (!x) return std::nullopt;
    sum += *x;
  }
  return sum / static_cast<double>(v.size());
}

/// The standard error of the mean of a value over the runs (sample standard deviation / √n): how far a threaded
/// study's mean may be off (the paper averages 3 runs); nullopt with fewer than 2 runs or when any run lacks it.
[[nodiscard]] inline std::optional<double> standard_error_of(const std::vector<std::optional<double>>& v) {
  const std::optional<double> m = mean_of(v);
  if (!m || v.size() < 2) return std::nullopt;
  double ss = 0.0;
  for (const auto& x : v) ss += (*x - *m) * (*x - *m);
  const double n = static_cast<double>(v.size());
  return std::sqrt(ss / (n - 1.0) / n);
}

/// Aggregates the runs of one cell: '-' (complete false) when any run did not track the whole sequence.
[[nodiscard]] inline Cell aggregate(const std::vector<RunRecord>& runs) {
  Cell c;
  c.runs = runs.size();
  if (runs.empty()) return c;
  std::vector<std::optional<double>> t, r, f, ms;
  c.complete = true;
  for (const RunRecord& x : runs) {
    // A complete run without an ATE (no ground truth) still completes; its cell shows no number.
    if (!x.complete) ++c.incomplete_runs;
    c.truncated = c.truncated || x.truncated;
    t.push_back(x.ate_t);
    r.push_back(x.ate_r_deg);
    f.push_back(x.ate_r_fitted_deg);
    ms.push_back(x.mean_ms_per_frame);
  }
  c.complete = c.incomplete_runs == 0;
  c.ms_per_frame = mean_of(ms);
  if (c.complete) {
    c.ate_t = mean_of(t);
    c.ate_t_sem = standard_error_of(t);
    c.ate_r_deg = mean_of(r);
    c.ate_r_fitted_deg = mean_of(f);
  }
  return c;
}

/// An average row: the mean of the cells' ATEs over `n` sequences; nullopt (printed '-') when one is missing.
struct Average {
  std::size_t sequences = 0;
  std::optional<double> ate_t, ate_r_deg, ate_r_fitted_deg;
};

/// Tables I–III over a set of records.
struct StudyTables {
  std::vector<std::string> sequences;  ///< row order
  std::vector<std::string> systems;    ///< column order (RunRecord::label)
  std::map<std::pair<std::string, std::string>, Cell> cells;  ///< (sequence, system)
  /// Per system, over every sequence (the paper's "Average" row: '-' unless the system completed them all).
  std::map<std::string, Average> average_all;
  /// Per system, over the sequences that every system completed (the comparable average).
  std::map<std::string, Average> average_common;
  std::vector<std::string> common_sequences;
  std::vector<RunRecord> records;

  [[nodiscard]] const Cell& cell(const std::string& sequence, const std::string& system) const {
    static const Cell kEmpty{};
    const auto it = cells.find({sequence, system});
    return it == cells.end() ? kEmpty : it->second;
  }
};

/// Builds the tables: rows `sequences`, columns `systems`, each cell the aggregate of its records.
[[nodiscard]] inline StudyTables build_tables(const std::vector<RunRecord>& records, std::vector<std::string> sequences,
                                              std::vector<std::string> systems) {
  StudyTables t;
  t.sequences = std::move(sequences);
  t.systems = std::move(systems);
  t.records = records;
  std::map<std::pair<std::string, std::string>, std::vector<RunRecord>> grouped;
  for (const RunRecord& r : records) grouped[{r.sequence, r.label()}].push_back(r);
  for (const auto& [key, runs] : grouped) t.cells[key] = aggregate(runs);
  for (const std::string& seq : t.sequences) {
    bool all = !t.systems.empty();
    for (const std::string& sys : t.systems) {
      const Cell& c = t.cell(seq, sys);
      all = all && c.runs > 0 && c.complete && c.ate_t.has_value();
    }
    if (all) t.common_sequences.push_back(seq);
  }
  const auto average = [&](const std::string& sys, const std::vector<std::string>& seqs) {
    Average a;
    a.sequences = seqs.size();
    if (seqs.empty()) return a;
    std::vector<std::optional<double>> v_t, v_r, v_f;
    for (const std::string& seq : seqs) {
      const Cell& c = t.cell(seq, sys);
      v_t.push_back(c.ate_t);
      v_r.push_back(c.ate_r_deg);
      v_f.push_back(c.ate_r_fitted_deg);
    }
    a.ate_t = mean_of(v_t);
    a.ate_r_deg = mean_of(v_r);
    a.ate_r_fitted_deg = mean_of(v_f);
    return a;
  };
  for (const std::string& sys : t.systems) {
    t.average_all[sys] = average(sys, t.sequences);
    t.average_common[sys] = average(sys, t.common_sequences);
  }
  return t;
}

/// Study-wide facts printed above the tables.
struct StudyInfo {
  std::string title = "flowslam study";
  std::string command;  ///< the command line that produced it
  std::string mode = "sequential";
  int runs = 1;
};

namespace detail {

inline std::string format(const char* fmt, double v) {
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

/// "0.1234 / 0.45 (0.40)" — ATE_T [m] / ATE_R [deg] (orientation-fitted ATE_R), "0.1234 ± 0.0056 / …" with the
/// standard error of ATE_T's mean over several runs; "-" when not complete; "…" not run.
inline std::string ate_text(std::size_t runs, bool complete, bool truncated, const std::optional<double>& t,
                            const std::optional<double>& r, const std::optional<double>& f,
                            const std::optional<double>& t_sem = std::nullopt) {
  if (runs == 0) return "…";
  if (!complete) return "-";
  if (!t) return "(no GT)";
  std::string s = format("%.4f", *t) + (t_sem ? " ± " + format("%.4f", *t_sem) : std::string()) + " / " +
                  (r ? format("%.2f", *r) : "?") + " (" + (f ? format("%.2f", *f) : "?") + ")";
  return truncated ? s + "*" : s;
}

inline std::string average_text(const Average& a) {
  if (!a.ate_t) return "-";  // a '-' among the sequences, or no sequence to average over
  return format("%.4f", *a.ate_t) + " / " + (a.ate_r_deg ? format("%.2f", *a.ate_r_deg) : "?") + " (" +
         (a.ate_r_fitted_deg ? format("%.2f", *a.ate_r_fitted_deg) : "?") + ")";
}

inline std::string header_row(const std::vector<std::string>& systems, const std::string& first) {
  std::string s = "| " + first + " |";
  for (const std::string& x : systems) s += " " + x + " |";
  s += "\n|---|";
  for (std::size_t i = 0; i < systems.size(); ++i) s += "---|";
  return s + "\n";
}

inline std::string opt_text(const char* fmt, const std::optional<double>& v) { return v ? format(fmt, *v) : "-"; }

}  // namespace detail

/// Tables I/II (ATE), III (time per frame) and the per-run details, as markdown.
[[nodiscard]] inline std::string tables_markdown(const StudyTables& t, const StudyInfo& info) {
  using detail::format;
  std::ostringstream o;
  o << "# " << info.title << "\n\n";
  if (!info.command.empty()) o << "```sh\n" << info.command << "\n```\n\n";
  o << info.mode << " mode, " << info.runs << (info.runs == 1 ? " run" : " runs") << " per system and sequence"
    << (info.runs > 1 ? " (the entries are means over the runs, ATE_T ± the standard error of its mean)" : "")
    << ".\n\n";
  std::map<std::string, int> builds;
  bool any_build = false;
  for (const RunRecord& r : t.records) {
    ++builds[r.build.empty() ? std::string("unrecorded") : r.build];
    any_build = any_build || !r.build.empty();
  }
  if (any_build) {
    o << "Runs by build (flowslam_study's compile time):";
    for (const auto& [b, n] : builds) o << " " << b << " (" << n << (n == 1 ? " run" : " runs") << ");";
    o << (builds.size() > 1 ? " **mixed builds: the library may differ between them**" : "") << "\n\n";
  }

  o << "## Table I/II: ATE_T [m] / ATE_R [deg] (orientation-fitted ATE_R)\n\n";
  o << detail::header_row(t.systems, "Sequence");
  for (const std::string& seq : t.sequences) {
    o << "| " << seq << " |";
    for (const std::string& sys : t.systems) {
      const Cell& c = t.cell(seq, sys);
      o << " " << detail::ate_text(c.runs, c.complete, c.truncated, c.ate_t, c.ate_r_deg, c.ate_r_fitted_deg, c.ate_t_sem)
        << " |";
    }
    o << "\n";
  }
  o << "| **Average** (all " << t.sequences.size() << ") |";
  for (const std::string& sys : t.systems) o << " " << detail::average_text(t.average_all.at(sys)) << " |";
  o << "\n| **Average** (the " << t.common_sequences.size() << " every system completed) |";
  for (const std::string& sys : t.systems) o << " " << detail::average_text(t.average_common.at(sys)) << " |";
  o << "\n\n'-': the system did not track the whole sequence in at least one run: it never initialized, or a frame "
       "after its initialization frame has no pose in the largest map (lost, or tracked in a new map). '*': the "
       "sequence has a dropped-frame gap; every system is scored on the frames before it, and completes when it "
       "tracked all of those. '…': not run yet. ATE: Sim(3) Umeyama alignment over every scored frame tracked in the "
       "largest map, RMSE (the paper's ATE_T and ATE_R; in parentheses ATE_R with the rotation fitted to the "
       "orientations).\n\n";

  o << "## Table III: mean time per frame [ms], image loading to pose output\n\n";
  o << detail::header_row(t.systems, "Sequence");
  std::map<std::string, std::vector<std::optional<double>>> per_system;
  for (const std::string& seq : t.sequences) {
    o << "| " << seq << " |";
    for (const std::string& sys : t.systems) {
      const Cell& c = t.cell(seq, sys);
      o << " " << (c.runs == 0 ? std::string("…") : detail::opt_text("%.1f", c.ms_per_frame)) << " |";
      if (c.runs > 0) per_system[sys].push_back(c.ms_per_frame);
    }
    o << "\n";
  }
  o << "| **Mean** |";
  for (const std::string& sys : t.systems) {
    const auto it = per_system.find(sys);
    o << " " << (it == per_system.end() ? std::string("…") : detail::opt_text("%.1f", mean_of(it->second))) << " |";
  }
  o << "\n\nImage loading + tracking (frontend and flow inference included), local mapping excluded: the paper's "
       "Table III quantity, in milliseconds.\n\n";

  o << "## Runs\n\n| Sequence | System | Mode | Run | Frames | Init | Gap | Scored | Untracked after init | "
       "First untracked | Maps | Tracked | ATE_T [m] | ATE_R [deg] | fitted [deg] | ms/frame | wall [s] | |\n"
       "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const RunRecord& r : t.records) {
    o << "| " << r.sequence << " | " << r.label() << " | " << r.mode << " | " << r.run << " | " << r.frames << " | "
      << (r.init_frame >= 0 ? std::to_string(r.init_frame) : std::string("-")) << " | "
      << (r.gap_frame >= 0 ? std::to_string(r.gap_frame) : std::string("")) << " | " << r.scored_frames << " | "
      << r.untracked_after_init << " | "
      << (r.first_untracked >= 0 ? std::to_string(r.first_untracked) : std::string("")) << " | " << r.maps << " | "
      << r.tracked_frames << " | "
      << detail::opt_text("%.4f", r.ate_t) << " | " << detail::opt_text("%.2f", r.ate_r_deg) << " | "
      << detail::opt_text("%.2f", r.ate_r_fitted_deg) << " | " << format("%.1f", r.mean_ms_per_frame) << " | "
      << format("%.0f", r.wall_s) << " | " << (r.complete ? (r.truncated ? "complete*" : "complete") : "-")
      << " |\n";
  }
  return o.str();
}

/// The same tables as JSON: {"mode", "runs", "sequences", "systems", "cells": [...], "average_all",
/// "average_common", "common_sequences", "records": [...]}.
[[nodiscard]] inline std::string tables_json(const StudyTables& t, const StudyInfo& info) {
  using detail::number;
  using detail::quote;
  std::ostringstream o;
  const auto list = [&](const std::vector<std::string>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) s += (i > 0 ? ", " : "") + quote(v[i]);
    return s + "]";
  };
  const auto averages = [&](const std::map<std::string, Average>& m) {
    std::string s = "{";
    bool first = true;
    for (const std::string& sys : t.systems) {
      const Average& a = m.at(sys);
      s += (first ? "\n    " : ",\n    ") + quote(sys) + ": {\"sequences\": " + std::to_string(a.sequences) +
           ", \"ate_t\": " + number(a.ate_t) + ", \"ate_r_deg\": " + number(a.ate_r_deg) +
           ", \"ate_r_fitted_deg\": " + number(a.ate_r_fitted_deg) + "}";
      first = false;
    }
    return s + "\n  }";
  };
  o << "{\n  \"title\": " << quote(info.title) << ",\n  \"command\": " << quote(info.command)
    << ",\n  \"mode\": " << quote(info.mode) << ",\n  \"runs\": " << info.runs << ",\n  \"sequences\": "
    << list(t.sequences) << ",\n  \"systems\": " << list(t.systems) << ",\n  \"cells\": [";
  bool first = true;
  for (const std::string& seq : t.sequences) {
    for (const std::string& sys : t.systems) {
      const Cell& c = t.cell(seq, sys);
      o << (first ? "\n    " : ",\n    ") << "{\"sequence\": " << quote(seq) << ", \"system\": " << quote(sys)
        << ", \"runs\": " << c.runs << ", \"complete\": " << (c.runs > 0 && c.complete ? "true" : "false")
        << ", \"incomplete_runs\": " << c.incomplete_runs << ", \"truncated\": " << (c.truncated ? "true" : "false")
        << ", \"ate_t\": " << number(c.ate_t) << ", \"ate_t_sem\": " << number(c.ate_t_sem)
        << ", \"ate_r_deg\": " << number(c.ate_r_deg)
        << ", \"ate_r_fitted_deg\": " << number(c.ate_r_fitted_deg) << ", \"ms_per_frame\": "
        << number(c.ms_per_frame) << "}";
      first = false;
    }
  }
  o << "\n  ],\n  \"average_all\": " << averages(t.average_all) << ",\n  \"average_common\": "
    << averages(t.average_common) << ",\n  \"common_sequences\": " << list(t.common_sequences)
    << ",\n  \"records\": [";
  for (std::size_t i = 0; i < t.records.size(); ++i) {
    std::string rec = record_json(t.records[i]);
    while (!rec.empty() && rec.back() == '\n') rec.pop_back();
    std::string indented;
    for (const char ch : rec) indented += ch == '\n' ? std::string("\n    ") : std::string(1, ch);
    o << (i > 0 ? ",\n    " : "\n    ") << indented;
  }
  o << "\n  ]\n}\n";
  return o.str();
}

}  // namespace flowslam_study

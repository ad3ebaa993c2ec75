// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io: trajectory files (TUM, EuRoC csv, KITTI 3×4, TartanAir) read and written exactly.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/io/detail/parse.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// The trajectory file formats flowslam reads and writes.
///  - `tum`: `stamp tx ty tz qx qy qz qw` (seconds, quaternion w last), `#` comments (TUM RGB-D, rpg, ORB-SLAM3's
///    `SaveTrajectoryTUM`/`SaveKeyFrameTrajectoryTUM`).
///  - `euroc`: ASL csv `timestamp[ns], p_x, p_y, p_z, q_w, q_x, q_y, q_z[, …]` (integer ns, w first; extra columns
///    such as velocities and biases are ignored), `#` header.
///  - `kitti`: 12 numbers per row, the row-major 3×4 [R|t] (camera-to-world), no time stamps.
///  - `tartanair`: `tx ty tz qx qy qz qw` per row, no time stamps (TartanAir's NED convention, taken as is).
enum class TrajectoryFormat { tum, euroc, kitti, tartanair };

/// Parses "tum", "euroc", "kitti", "tartanair"; nullopt otherwise.
[[nodiscard]] inline std::optional<TrajectoryFormat> parse_trajectory_format(std::string_view name) {
  if (name == "tum") return TrajectoryFormat::tum;
  if (name == "euroc") return TrajectoryFormat::euroc;
  if (name == "kitti") return TrajectoryFormat::kitti;
  if (name == "tartanair") return TrajectoryFormat::tartanair;
  return std::nullopt;
}

[[nodiscard]] inline bool format_has_timestamps(TrajectoryFormat f) {
  return f == TrajectoryFormat::tum || f == TrajectoryFormat::euroc;
}

/// A sequence of poses T_world_body, optionally time-stamped (integer ns, strictly increasing when present).
struct Trajectory {
  std::vector<TimestampNs> stamps_ns;  ///< empty for formats without time stamps (KITTI, TartanAir)
  std::vector<SE3d> poses;
  /// The same stamps as double seconds, exactly as the peer tools hold them (strtod of the text; ns / 1e9 for EuRoC
  /// csv), for peer-compatible association (eval/association.hpp). Empty: derived from stamps_ns.
  std::vector<double> stamps_s;
  /// KITTI only: each row's 3×3 block exactly as written (files keep 6–9 digits, so it is orthonormal only to
  /// ~1e-7). `poses` hold its projection onto SO(3); evo's RPE multiplies the raw blocks, so eval/rpe.hpp uses these
  /// to reproduce evo to 1e-6 on small relative errors. Empty for the other formats.
  std::vector<Mat3d> file_rotations;

  [[nodiscard]] std::size_t size() const noexcept { return poses.size(); }
  [[nodiscard]] bool empty() const noexcept { return poses.empty(); }
  [[nodiscard]] bool has_timestamps() const noexcept { return !stamps_ns.empty(); }
  /// stamps_s, or stamps_ns / 1e9 where they were not read from a file.
  [[nodiscard]] std::vector<double> seconds() const {
    if (stamps_s.size() == stamps_ns.size()) return stamps_s;
    std::vector<double> s;
    s.reserve(stamps_ns.size());
    for (const TimestampNs t : stamps_ns) s.push_back(static_cast<double>(t) / 1e9);
    return s;
  }
};

/// Seconds as double (for display and plots only; association works on the integer ns).
[[nodiscard]] inline double ns_to_seconds(TimestampNs t) { return static_cast<double>(t) * 1e-9; }

namespace detail {

/// Orthonormality tolerance on a file's 3×3 rotation block (KITTI rows keep ~6–9 digits).
inline constexpr double kRotationOrthoTolerance = 1e-3;

inline SE3d checked_pose_from_rows(const double* m12, const std::string& file, long line, Mat3d& R) {
  Vec3d t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = m12[r * 4 + c];
    t(r) = m12[r * 4 + 3];
  }
  const double ortho_error = (R.transpose() * R - Mat3d::Identity()).cwiseAbs().maxCoeff();
  if (!(ortho_error <= kRotationOrthoTolerance) || R.determinant() <= 0.0) {
    throw ParseError(file, line,
                     "the 3x3 block is not a rotation (|RᵀR − I| = " + std::to_string(ortho_error) +
                         ", det = " + std::to_string(R.determinant()) + ")");
  }
  return SE3d(SO3d::from_matrix(R), t);
}

inline void check_increasing(const std::vector<TimestampNs>& stamps, const std::vector<TextLine>& lines,
                             const std::string& file, bool allow_duplicates) {
  for (std::size_t i = 1; i < stamps.size(); ++i) {
    if (stamps[i] == stamps[i - 1]) {
      if (allow_duplicates) continue;
      throw ParseError(file, lines[i].number,
                       "duplicate timestamp (same as line " + std::to_string(lines[i - 1].number) +
                           "; to evaluate such a file as evo and rpg do, allow them: TrajectoryReadOptions::allow_duplicate_stamps, flowslam_eval --allow-duplicate-stamps)");
    }
    if (stamps[i] < stamps[i - 1]) {
      throw ParseError(file, lines[i].number,
                       "timestamps are not sorted (earlier than line " + std::to_string(lines[i - 1].number) + ")");
    }
  }
}

inline std::string format_seconds(TimestampNs t) {
  // Exact decimal text of an integer ns time (no round trip through double).
  const bool negative = t < 0;
  const auto mag = static_cast<unsigned long long>(negative ? -t : t);
  char buf[48];
  std::snprintf(buf, sizeof buf, "%s%llu.%09llu", negative ? "-" : "", mag / 1000000000ULL, mag % 1000000000ULL);
  return buf;
}

}  // namespace detail

/// Options of read_trajectory.
struct TrajectoryReadOptions {
  /// Real estimates contain repeated time stamps (evo's V102.txt has 4, its fr2_desk ground truth 1); evo and rpg
  /// keep both poses. flowslam refuses them unless this is set, and then keeps them in file order like the peers.
  bool allow_duplicate_stamps = false;
};

/// Reads a trajectory file. Every malformed line (wrong field count, non-finite number, non-unit quaternion
/// beyond detail::kQuaternionNormTolerance, non-rotation matrix), unsorted or (unless allowed) duplicate time stamps
/// and an empty file raise ParseError / Error naming the file and line.
[[nodiscard]] inline Trajectory read_trajectory(const std::filesystem::path& path, TrajectoryFormat format,
                                                const TrajectoryReadOptions& options = {}) {
  const std::string file = path.string();
  const auto lines = detail::read_data_lines(path);
  if (lines.empty()) throw Error(file + ": the trajectory file holds no pose");

  Trajectory traj;
  traj.poses.reserve(lines.size());
  if (format_has_timestamps(format)) traj.stamps_ns.reserve(lines.size());

  for (const auto& line : lines) {
    const auto fields = detail::split_fields(line.text, format == TrajectoryFormat::euroc ? "," : " \t,");
    const auto number = [&](std::size_t i, const char* what) {
      return detail::expect_finite_double(fields[i], file, line.number, what);
    };
    const auto require_fields = [&](std::size_t n, bool at_least) {
      if (fields.size() == n || (at_least && fields.size() > n)) return;
      throw ParseError(file, line.number,
                       "expected " + std::string(at_least ? "at least " : "") + std::to_string(n) + " fields, got " +
                           std::to_string(fields.size()));
    };
    switch (format) {
      case TrajectoryFormat::tum: {
        require_fields(8, false);
        traj.stamps_ns.push_back(detail::expect_timestamp_ns(fields[0], file, line.number));
        traj.stamps_s.push_back(std::strtod(std::string(fields[0]).c_str(), nullptr));  // as numpy/Python parse it
        const Vec3d t(number(1, "tx"), number(2, "ty"), number(3, "tz"));
        const auto q = detail::checked_unit_quaternion(number(7, "qw"), number(4, "qx"), number(5, "qy"),
                                                       number(6, "qz"), file, line.number);
        traj.poses.emplace_back(q, t);
        break;
      }
      case TrajectoryFormat::euroc: {
        require_fields(8, true);
        traj.stamps_ns.push_back(detail::expect_int64(fields[0], file, line.number, "timestamp [ns]"));
        traj.stamps_s.push_back(static_cast<double>(traj.stamps_ns.back()) / 1e9);  // evo: loadtxt(ns) / 1e9
        const Vec3d t(number(1, "p_x"), number(2, "p_y"), number(3, "p_z"));
        const auto q = detail::checked_unit_quaternion(number(4, "q_w"), number(5, "q_x"), number(6, "q_y"),
                                                       number(7, "q_z"), file, line.number);
        traj.poses.emplace_back(q, t);
        break;
      }
      case TrajectoryFormat::kitti: {
        require_fields(12, false);
        double m[12];
        for (std::size_t i = 0; i < 12; ++i) m[i] = number(i, "matrix entry");
        Mat3d R_file;
        traj.poses.push_back(detail::checked_pose_from_rows(m, file, line.number, R_file));
        traj.file_rotations.push_back(R_file);
        break;
      }
      case TrajectoryFormat::tartanair: {
        require_fields(7, false);
        const Vec3d t(number(0, "tx"), number(1, "ty"), number(2, "tz"));
        const auto q = detail::checked_unit_quaternion(number(6, "qw"), number(3, "qx"), number(4, "qy"),
                                                       number(5, "qz"), file, line.number);
        traj.poses.emplace_back(q, t);
        break;
      }
    }
  }
  if (traj.has_timestamps()) detail::check_increasing(traj.stamps_ns, lines, file, options.allow_duplicate_stamps);
  return traj;
}

/// Writes a trajectory (17 significant digits, time stamps exact). A format with time stamps needs them.
inline void write_trajectory(const std::filesystem::path& path, const Trajectory& traj, TrajectoryFormat format) {
  if (format_has_timestamps(format) && traj.stamps_ns.size() != traj.poses.size()) {
    throw Error(path.string() + ": this trajectory format needs one time stamp per pose (" +
                std::to_string(traj.stamps_ns.size()) + " stamps for " + std::to_string(traj.poses.size()) +
                " poses)");
  }
  std::ofstream out(path);
  if (!out) throw Error("cannot open '" + path.string() + "' for writing");
  char buf[512];
  if (format == TrajectoryFormat::euroc) out << "#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w [],q_x [],q_y [],q_z []\n";
  if (format == TrajectoryFormat::tum) out << "# timestamp tx ty tz qx qy qz qw\n";
  for (std::size_t i = 0; i < traj.poses.size(); ++i) {
    const SE3d& T = traj.poses[i];
    const Vec3d& t = T.translation();
    const Eigen::Quaterniond q = T.so3().quaternion();
    switch (format) {
      case TrajectoryFormat::tum:
        std::snprintf(buf, sizeof buf, "%s %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                      detail::format_seconds(traj.stamps_ns[i]).c_str(), t.x(), t.y(), t.z(), q.x(), q.y(), q.z(),
                      q.w());
        break;
      case TrajectoryFormat::euroc:
        std::snprintf(buf, sizeof buf, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                      static_cast<long long>(traj.stamps_ns[i]), t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z());
        break;
      case TrajectoryFormat::kitti: {
        const Mat3d R = T.rotation_matrix();
        std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                      R(0, 0), R(0, 1), R(0, 2), t.x(), R(1, 0), R(1, 1), R(1, 2), t.y(), R(2, 0), R(2, 1), R(2, 2),
                      t.z());
        break;
      }
      case TrajectoryFormat::tartanair:
        std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", t.x(), t.y(), t.z(), q.x(),
                      q.y(), q.z(), q.w());
        break;
    }
    out << buf;
  }
  if (!out) throw Error("I/O error while writing '" + path.string() + "'");
}

// ---- TartanAir's NED convention ---------------------------------------------------------------------------------
//
// TartanAir's pose_left.txt gives T_ned_body: the world is North-East-Down and the body axes are x forward,
// y right, z down. flowslam works in the camera optical convention (x right, y down, z forward) for both the world
// and the camera. With P the axis permutation (optical ← NED): x_opt = y_ned, y_opt = z_ned, z_opt = x_ned,
//   T_world_cam = P · T_ned_body · Pᵀ,
// which is the column permutation [1, 2, 0, 4, 5, 3, 6] of (tx ty tz qx qy qz qw) that DROID-SLAM applies.

/// The rotation P taking NED (or TartanAir body) coordinates to camera optical coordinates.
[[nodiscard]] inline Mat3d tartanair_optical_R_ned() {
  Mat3d P;
  P << 0, 1, 0,  //
      0, 0, 1,   //
      1, 0, 0;
  return P;
}

/// T_world_cam (optical world and camera) from a TartanAir pose T_ned_body.
[[nodiscard]] inline SE3d tartanair_optical_from_ned(const SE3d& T_ned_body) {
  const SE3d P(SO3d::from_matrix(tartanair_optical_R_ned()), Vec3d::Zero());
  return P * T_ned_body * P.inverse();
}

/// A TartanAir pose T_ned_body from T_world_cam in the optical convention (inverse of tartanair_optical_from_ned).
[[nodiscard]] inline SE3d tartanair_ned_from_optical(const SE3d& T_world_cam) {
  const SE3d P(SO3d::from_matrix(tartanair_optical_R_ned()), Vec3d::Zero());
  return P.inverse() * T_world_cam * P;
}

FLOWSLAM_END_NAMESPACE

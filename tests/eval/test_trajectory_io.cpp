// SPDX-License-Identifier: BSD-3-Clause
// Trajectory files: exact round trips in every format, and every kind of bad input as a located error.
#include <filesystem>
#include <fstream>
#include <string>

#include <catch2/catch.hpp>

#include "flowslam/io/trajectory.hpp"

using namespace flowslam;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "flowslam_test_trajectory_io";
  fs::create_directories(dir);
  return dir / name;
}

fs::path write_text(const std::string& name, const std::string& text) {
  const fs::path p = scratch(name);
  std::ofstream(p) << text;
  return p;
}

Trajectory sample(std::size_t n) {
  Trajectory t;
  for (std::size_t i = 0; i < n; ++i) {
    const double a = 0.1 * static_cast<double>(i);
    t.poses.emplace_back(SO3d::exp(Vec3d(0.3 * a, -0.2, a)), Vec3d(a, 2.0 * a * a, -1.0 / (1.0 + a)));
    t.stamps_ns.push_back(1'403'636'579'763'555'584LL + static_cast<TimestampNs>(i) * 33'333'333);
  }
  return t;
}

}  // namespace

TEST_CASE("trajectories round-trip through every format", "[io][trajectory]") {
  const Trajectory t = sample(25);
  for (const auto fmt : {TrajectoryFormat::tum, TrajectoryFormat::euroc, TrajectoryFormat::kitti,
                         TrajectoryFormat::tartanair}) {
    const fs::path p = scratch("roundtrip.txt");
    write_trajectory(p, t, fmt);
    const Trajectory back = read_trajectory(p, fmt);
    REQUIRE(back.size() == t.size());
    REQUIRE(back.has_timestamps() == format_has_timestamps(fmt));
    if (back.has_timestamps()) CHECK(back.stamps_ns == t.stamps_ns);
    for (std::size_t i = 0; i < t.size(); ++i) {
      CHECK((back.poses[i].translation() - t.poses[i].translation()).norm() < 1e-14);
      CHECK((back.poses[i].rotation_matrix() - t.poses[i].rotation_matrix()).norm() < 1e-14);
    }
  }
}

TEST_CASE("time stamps are parsed exactly, including exponent notation", "[io][trajectory]") {
  const auto p = write_text("stamps.txt",
                            "# timestamp tx ty tz qx qy qz qw\n"
                            "1.403638128940097094e+09 0 0 0 0 0 0 1\n"
                            "1403638128.945097 0 0 0 0 0 0 1\n"
                            "1403638129 0 0 0 0 0 0 1\n");
  const Trajectory t = read_trajectory(p, TrajectoryFormat::tum);
  REQUIRE(t.stamps_ns == std::vector<TimestampNs>{1403638128940097094LL, 1403638128945097000LL, 1403638129000000000LL});
}

TEST_CASE("TartanAir NED poses convert to the optical frame and back", "[io][trajectory]") {
  // A body moving along NED x (north, forward) moves along the optical z (forward); NED z (down) is optical y.
  const SE3d T_ned_body(SO3d(), Vec3d(1.0, 2.0, 3.0));
  const SE3d T_world_cam = tartanair_optical_from_ned(T_ned_body);
  CHECK((T_world_cam.translation() - Vec3d(2.0, 3.0, 1.0)).norm() < 1e-15);
  // A body yawed 90° (facing east) looks along optical +x.
  const SE3d yawed(SO3d::exp(Vec3d(0, 0, M_PI / 2)), Vec3d::Zero());
  const Vec3d forward_world = tartanair_optical_from_ned(yawed).so3() * Vec3d(0, 0, 1);
  CHECK((forward_world - Vec3d(1, 0, 0)).norm() < 1e-12);
  const SE3d back = tartanair_ned_from_optical(tartanair_optical_from_ned(sample(3).poses[2]));
  CHECK((back.matrix() - sample(3).poses[2].matrix()).norm() < 1e-12);
}

TEST_CASE("bad trajectory files are errors that name the file and line", "[io][trajectory][bad-input]") {
  struct BadCase {
    const char* name;
    TrajectoryFormat format;
    const char* text;
    const char* message;
  };
  const BadCase cases[] = {
      {"truncated.txt", TrajectoryFormat::tum, "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0\n", ":2: expected 8 fields, got 6"},
      {"nan.txt", TrajectoryFormat::tum, "1.0 0 nan 0 0 0 0 1\n", ":1: ty: 'nan' is not a finite number"},
      {"inf.txt", TrajectoryFormat::tartanair, "0 0 0 0 0 0 1\ninf 0 0 0 0 0 1\n", ":2: tx: 'inf'"},
      {"garbage.txt", TrajectoryFormat::tum, "1.0 0 0 0x 0 0 0 1\n", ":1: tz: '0x'"},
      {"quat.txt", TrajectoryFormat::tum, "1.0 0 0 0 0 0 0 2\n", ":1: quaternion is not unit"},
      {"unsorted.txt", TrajectoryFormat::tum, "2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n", ":2: timestamps are not sorted"},
      {"duplicate.txt", TrajectoryFormat::tum, "# c\n1.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n", ":3: duplicate timestamp"},
      {"empty.txt", TrajectoryFormat::tum, "# only a comment\n\n", "holds no pose"},
      {"badstamp.txt", TrajectoryFormat::tum, "12:30 0 0 0 0 0 0 1\n", ":1: timestamp"},
      {"euroc.csv", TrajectoryFormat::euroc, "#t,x\n1403636579763555584,1,2,3,1,0,0\n", ":2: expected at least 8"},
      {"euroc_stamp.csv", TrajectoryFormat::euroc, "1.5,1,2,3,1,0,0,0\n", ":1: timestamp [ns]: '1.5' is not an integer"},
      {"kitti.txt", TrajectoryFormat::kitti, "1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n", ":2: the 3x3 block is not a rotation"},
      {"kitti_short.txt", TrajectoryFormat::kitti, "1 0 0 0 0 1 0 0 0 0 1\n", ":1: expected 12 fields, got 11"},
  };
  for (const auto& c : cases) {
    const auto p = write_text(c.name, c.text);
    INFO(c.name);
    REQUIRE_THROWS_AS(read_trajectory(p, c.format), Error);
    REQUIRE_THROWS_WITH(read_trajectory(p, c.format), Catch::Contains(c.name) && Catch::Contains(c.message));
  }
  REQUIRE_THROWS_WITH(read_trajectory(scratch("does_not_exist.txt"), TrajectoryFormat::tum),
                      Catch::Contains("does_not_exist.txt"));
}

TEST_CASE("duplicate stamps are kept only when allowed", "[io][trajectory]") {
  const auto p = write_text("dup_ok.txt", "1.0 0 0 0 0 0 0 1\n1.0 1 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1\n");
  REQUIRE_THROWS_AS(read_trajectory(p, TrajectoryFormat::tum), ParseError);
  const Trajectory t = read_trajectory(p, TrajectoryFormat::tum, {.allow_duplicate_stamps = true});
  REQUIRE(t.size() == 3);
  CHECK(t.poses[1].translation().x() == 1.0);
  const auto unsorted = write_text("dup_unsorted.txt", "2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n");
  REQUIRE_THROWS_AS(read_trajectory(unsorted, TrajectoryFormat::tum, {.allow_duplicate_stamps = true}), ParseError);
}

TEST_CASE("a slightly non-unit quaternion is renormalised", "[io][trajectory]") {
  const auto p = write_text("nearly_unit.txt", "1.0 0 0 0 0 0 0.7072 0.7072\n");
  const Trajectory t = read_trajectory(p, TrajectoryFormat::tum);
  CHECK(t.poses[0].so3().quaternion().norm() == Approx(1.0).epsilon(1e-15));
}

TEST_CASE("writing a stamped format without stamps is refused", "[io][trajectory]") {
  Trajectory t = sample(3);
  t.stamps_ns.clear();
  REQUIRE_THROWS_AS(write_trajectory(scratch("nostamps.txt"), t, TrajectoryFormat::tum), Error);
  REQUIRE_NOTHROW(write_trajectory(scratch("nostamps.txt"), t, TrajectoryFormat::kitti));
}

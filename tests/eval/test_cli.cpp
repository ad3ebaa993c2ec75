// SPDX-License-Identifier: BSD-3-Clause
// flowslam_eval as a user runs it: files in, table / JSON / plot out, clear errors and exit codes.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <catch2/catch.hpp>

#include "flowslam/io/trajectory.hpp"
#include "support/data.hpp"
#include "support/mini_json.hpp"

#ifdef FLOWSLAM_EVAL_EXE
namespace {

namespace fs = std::filesystem;
using namespace flowslam;

struct Run {
  int exit_code;
  std::string output;
};

// Per process: ctest -j runs the cases of this file as parallel processes.
fs::path scratch(const std::string& name) {
  return fs::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
}

Run run(const std::string& args) {
  const fs::path log = scratch("flowslam_test_cli.log");
  const std::string cmd = std::string(FLOWSLAM_EVAL_EXE) + " " + args + " > " + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(log);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, text};
}

fs::path dir() {
  const fs::path d = scratch("flowslam_test_cli");
  fs::create_directories(d);
  return d;
}

}  // namespace

TEST_CASE("flowslam_eval writes the table, the JSON keys and the plot", "[eval][cli]") {
  Trajectory gt, est;
  for (int i = 0; i < 300; ++i) {
    const double a = 0.02 * i;
    gt.poses.emplace_back(SO3d::exp(Vec3d(0, a, 0.1)), Vec3d(std::cos(a), 0.5 * std::sin(2 * a), std::sin(a)));
    gt.stamps_ns.push_back(1'000'000'000'000'000'000LL + i * 33'333'333LL);
  }
  est = gt;
  for (auto& T : est.poses) T = SE3d(T.so3(), 0.5 * T.translation());  // monocular scale 0.5
  write_trajectory(dir() / "gt.txt", gt, TrajectoryFormat::tum);
  write_trajectory(dir() / "est.txt", est, TrajectoryFormat::tum);
  const fs::path json = dir() / "report.json", plot = dir() / "plot.png";
  fs::remove(json);
  fs::remove(plot);

  const Run r = run((dir() / "gt.txt").string() + " " + (dir() / "est.txt").string() + " --json " + json.string() +
                    " --plot " + plot.string());
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK(r.output.find("ATE_T [m]") != std::string::npos);
  const auto report = flowslam::testing::read_json_file(json.string());
  CHECK(report["scale"].num() == Approx(2.0).epsilon(1e-9));
  CHECK(report["ate_t_rmse"].num() < 1e-9);
  CHECK(report["n_matched"].num() == 300);
  CHECK(report["coverage"].num() == 1.0);
  for (const char* key : {"ate_r_rmse_deg", "ate_r_fitted_rmse_deg", "rpe_r_1frame_rmse_deg"}) CHECK(report.has(key));
  REQUIRE(fs::exists(plot));
  CHECK(fs::file_size(plot) > 5000);

  // SE(3) alignment and a partial range.
  const Run se3 = run((dir() / "gt.txt").string() + " " + (dir() / "est.txt").string() + " --align se3 --end 50% --json " +
                      json.string());
  REQUIRE(se3.exit_code == 0);
  CHECK(flowslam::testing::read_json_file(json.string())["n_gt"].num() == 150);
  CHECK(flowslam::testing::read_json_file(json.string())["scale"].num() == 1.0);
}

TEST_CASE("flowslam_eval reports bad input and bad options clearly", "[eval][cli]") {
  std::ofstream(dir() / "bad.txt") << "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0\n";
  Run r = run((dir() / "bad.txt").string() + " " + (dir() / "bad.txt").string());
  CHECK(r.exit_code == 1);
  CHECK(r.output.find("bad.txt:2: expected 8 fields, got 6") != std::string::npos);
  r = run("only_one_file.txt");
  CHECK(r.exit_code == 2);
  CHECK(r.output.find("expected two files") != std::string::npos);
  r = run("a.txt b.txt --align sim7");
  CHECK(r.exit_code == 2);
  CHECK(r.output.find("unknown alignment 'sim7'") != std::string::npos);
  r = run("a.txt b.txt --start 12q");
  CHECK(r.exit_code == 2);
}

TEST_CASE("flowslam_eval reproduces evo on a real file pair", "[eval][cli]") {
  FLOWSLAM_REQUIRE_DATA(data, "trajectories");
  const fs::path json = dir() / "kitti.json";
  const Run r = run((data / "KITTI_00_gt.txt").string() + " " + (data / "KITTI_00_ORB.txt").string() +
                    " --gt-format kitti --align se3 --json " + json.string());
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  // evo's own stored `evo_ape kitti ... -a` result.
  CHECK(flowslam::testing::read_json_file(json.string())["ate_t_rmse"].num() == Approx(1.3034497145650266).epsilon(1e-9));
}
#endif

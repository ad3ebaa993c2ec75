// SPDX-License-Identifier: BSD-3-Clause
// Tests of the dataset readers on small fixture sequences written to a temp dir, good and bad.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "fixtures.hpp"
#include "flowslam/io/dataset/open_dataset.hpp"

using namespace flowslam;
using flowslam::testing::error_of;
using flowslam::testing::TempDir;
using flowslam::testing::write_gray_image;
using flowslam::testing::write_image;
using flowslam::testing::write_text;
using Catch::Matchers::Contains;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string frame_name(const char* fmt, std::size_t i) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, i);
  return buf;
}

/// A pose → "tx ty tz qx qy qz qw" with full precision.
std::string tum_pose_fields(const Eigen::Quaterniond& q, const Vec3d& t) {
  char buf[256];
  std::snprintf(buf, sizeof(buf), "%.17g %.17g %.17g %.17g %.17g %.17g %.17g", t.x(), t.y(), t.z(), q.x(), q.y(),
                q.z(), q.w());
  return buf;
}

double max_abs_diff(const SE3d& a, const SE3d& b) { return (a.matrix() - b.matrix()).cwiseAbs().maxCoeff(); }

Eigen::Quaterniond yaw_z(double angle) { return Eigen::Quaterniond(Eigen::AngleAxisd(angle, Vec3d::UnitZ())); }

const char* const kSmallPinhole =
    "%YAML:1.0\nCamera.fx: 100\nCamera.fy: 101\nCamera.cx: 8\nCamera.cy: 6\nCamera.width: 16\nCamera.height: 12\n";

// ---- TartanAir -------------------------------------------------------------------------------------------------

void make_tartanair(const std::filesystem::path& root, const std::vector<std::string>& pose_lines, int w = 640,
                    int h = 480) {
  std::string poses;
  for (std::size_t i = 0; i < pose_lines.size(); ++i) {
    write_image(root / "image_left" / frame_name("%06zu_left.png", i), w, h);
    poses += pose_lines[i] + "\n";
  }
  write_text(root / "pose_left.txt", poses);
}

}  // namespace

TEST_CASE("TartanAir: frames, default camera, times at 10 Hz", "[io][dataset][tartanair]") {
  TempDir dir;
  const auto root = dir / "P000";
  make_tartanair(root, {"0 0 0 0 0 0 1", "1 0 0 0 0 0 1", "2 0 0 0 0 0 1"});
  const TartanAirDataset d(root);
  REQUIRE(d.size() == 3);
  CHECK(d.name() == "tartanair:P000");
  const CameraCalibration& c = d.camera();
  CHECK((c.fx == 320.0 && c.fy == 320.0 && c.cx == 320.0 && c.cy == 240.0));
  CHECK((c.width == 640 && c.height == 480));
  CHECK(c.distortion.empty());
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(d.frames()[i].index == i);
    CHECK(d.frames()[i].t_ns == static_cast<TimestampNs>(i) * 100'000'000);
    CHECK(d.frames()[i].image_path.filename() == frame_name("%06zu_left.png", i));
    CHECK(d.frames()[i].T_world_cam.has_value());
  }
  const cv::Mat img = d.load_image(1);
  CHECK(img.type() == CV_8UC1);
  CHECK((img.cols == 640 && img.rows == 480));
  CHECK_THAT(error_of([&] { (void)d.load_image(3); }), Contains("out of range"));
  // The RGB PNGs come back from cv::imread as BGR (b 10, g 120, r 240): the default converts them with their true
  // channel order, 0.299 r + 0.587 g + 0.114 b = 143.3, not the 100.8 of ORB-SLAM3's swapped Camera.RGB 1 weights.
  CHECK_FALSE(c.rgb);
  CHECK(img.at<std::uint8_t>(0, 0) == 143);
}

TEST_CASE("TartanAir: NED poses become optical-frame poses, T = P T_ned Pᵀ", "[io][dataset][tartanair]") {
  TempDir dir;
  const auto root = dir / "seq";
  const Eigen::Quaterniond yaw90 = yaw_z(kPi / 2);  // NED yaw: about z (down), nose turns right (east)
  // Frames 0-1: body at rest orientation, moving 1 m along NED x (forward/north).
  // Frames 2-3: body yawed 90°, moving 1 m along its own forward axis (= NED y, east).
  // Frame 4: an arbitrary pose, to check against DROID-SLAM's column permutation [1,2,0,4,5,3,6].
  const Eigen::Quaterniond q_any = Eigen::Quaterniond(0.3, -0.5, 0.7, 0.4).normalized();
  make_tartanair(root, {tum_pose_fields(Eigen::Quaterniond::Identity(), Vec3d(0, 0, 0)),
                        tum_pose_fields(Eigen::Quaterniond::Identity(), Vec3d(1, 0, 0)),
                        tum_pose_fields(yaw90, Vec3d(5, 0, 0)), tum_pose_fields(yaw90, Vec3d(5, 1, 0)),
                        tum_pose_fields(q_any, Vec3d(-12.8, 13.3, -8.3))});
  const TartanAirDataset d(root);
  const auto T = [&](std::size_t i) { return *d.frames()[i].T_world_cam; };

  // A body moving along NED x moves along the camera's z (its optical axis), and the level camera looks along +z.
  const Vec3d step01 = T(1).translation() - T(0).translation();
  CHECK((step01 - Vec3d(0, 0, 1)).norm() < 1e-12);
  CHECK((T(0).rotation_matrix() - Mat3d::Identity()).cwiseAbs().maxCoeff() < 1e-12);
  // Moving forward after a yaw: displacement is along the camera's own optical axis, and along world x (right).
  const Vec3d step23 = T(3).translation() - T(2).translation();
  const Vec3d cam_z_in_world = T(2).rotation_matrix() * Vec3d::UnitZ();
  CHECK((step23 - cam_z_in_world).norm() < 1e-12);
  CHECK((step23 - Vec3d(1, 0, 0)).norm() < 1e-12);
  // Camera y (down) stays world y (down) under a yaw: NED's z.
  CHECK((T(2).rotation_matrix() * Vec3d::UnitY() - Vec3d::UnitY()).norm() < 1e-12);
  // NED yaw about z_down = rotation about the optical world's y axis.
  const Eigen::AngleAxisd aa(T(2).rotation_matrix());
  CHECK(aa.angle() == Approx(kPi / 2));
  CHECK((aa.axis() - Vec3d::UnitY()).norm() < 1e-12);

  // DROID-SLAM's permutation of (tx ty tz qx qy qz qw) by [1,2,0,4,5,3,6].
  const double v[7] = {-12.8, 13.3, -8.3, q_any.x(), q_any.y(), q_any.z(), q_any.w()};
  const SE3d droid(Eigen::Quaterniond(v[6], v[4], v[5], v[3]), Vec3d(v[1], v[2], v[0]));
  CHECK(max_abs_diff(T(4), droid) < 1e-12);
}

TEST_CASE("TartanAir: sequence.yaml and explicit settings", "[io][dataset][tartanair]") {
  TempDir dir;
  const auto root = dir / "seq";
  make_tartanair(root, {"0 0 0 0 0 0 1", "0 0 0 0 0 0 1"}, 16, 12);
  SECTION("sequence.yaml in the folder is used, its fps gives the times") {
    write_text(root / "sequence.yaml", std::string(kSmallPinhole) + "Camera.fps: 4\n");
    const TartanAirDataset d(root);
    CHECK(d.camera().fx == 100.0);
    CHECK(d.frames()[1].t_ns == 250'000'000);
    CHECK(d.load_image(0).cols == 16);
  }
  SECTION("without Camera.fps the TartanAir default 10 Hz stays") {
    write_text(root / "sequence.yaml", kSmallPinhole);
    const TartanAirDataset d(root);
    CHECK(d.camera().fps == 10.0);
    CHECK(d.frames()[1].t_ns == 100'000'000);
  }
  SECTION("an explicit settings path wins over sequence.yaml") {
    write_text(root / "sequence.yaml", "%YAML:1.0\nCamera.fx: bad\n");
    write_text(dir / "other.yaml", kSmallPinhole);
    const TartanAirDataset d(root, dir / "other.yaml");
    CHECK(d.camera().fy == 101.0);
  }
  SECTION("an optional times.txt (written by flowslam's generator) gives the times") {
    write_text(root / "times.txt", "0.0\n0.3\n");
    CHECK(TartanAirDataset(root).frames()[1].t_ns == 300'000'000);
    write_text(root / "times.txt", "0.0\n");
    CHECK_THAT(error_of([&] { TartanAirDataset d(root); }),
               Contains("times.txt") && Contains("1 times") && Contains("2 images"));
    write_text(root / "times.txt", "0.3\n0.3\n");
    CHECK_THAT(error_of([&] { TartanAirDataset d(root); }), Contains("times.txt:2:") && Contains("duplicate"));
  }
  SECTION("a missing explicit settings file is an error") {
    CHECK_THAT(error_of([&] { TartanAirDataset d(root, dir / "missing.yaml"); }), Contains("missing.yaml"));
  }
  SECTION("the default camera does not fit 16x12 images: load_image says so") {
    const TartanAirDataset d(root);
    CHECK_THAT(error_of([&] { (void)d.load_image(0); }), Contains("16x12") && Contains("640x480"));
  }
}

TEST_CASE("TartanAir: bad input is a clear error", "[io][dataset][tartanair]") {
  TempDir dir;
  const auto root = dir / "seq";
  make_tartanair(root, {"0 0 0 0 0 0 1", "0 0 0 0 0 0 1", "0 0 0 0 0 0 1"});
  const auto pose_file = root / "pose_left.txt";
  const auto err = [&](const std::string& poses) {
    write_text(pose_file, poses);
    return error_of([&] { TartanAirDataset d(root); });
  };
  SECTION("fewer poses than images names both") {
    CHECK_THAT(err("0 0 0 0 0 0 1\n0 0 0 0 0 0 1\n"),
               Contains("pose_left.txt") && Contains("image_left") && Contains("2 poses") && Contains("3 images"));
  }
  SECTION("an empty pose file") { CHECK_THAT(err(""), Contains("0 poses")); }
  SECTION("a truncated line") {
    CHECK_THAT(err("0 0 0 0 0 0 1\n0 0 0 0 0\n0 0 0 0 0 0 1\n"),
               Contains("pose_left.txt:2:") && Contains("7 fields"));
  }
  SECTION("NaN") {
    CHECK_THAT(err("0 0 0 0 0 0 1\n0 nan 0 0 0 0 1\n0 0 0 0 0 0 1\n"), Contains("pose_left.txt:2:") && Contains("ty"));
  }
  SECTION("inf") { CHECK_THAT(err("0 0 0 0 0 0 1\n0 0 0 0 0 0 1\ninf 0 0 0 0 0 1\n"), Contains("pose_left.txt:3:")); }
  SECTION("garbage after a number") {
    CHECK_THAT(err("0 0 0 0 0 0 1x\n0 0 0 0 0 0 1\n0 0 0 0 0 0 1\n"), Contains("pose_left.txt:1:") && Contains("qw"));
  }
  SECTION("a non-unit quaternion") {
    CHECK_THAT(err("0 0 0 0 0 0 1\n0 0 0 0 0 0 1\n0 0 0 0 0 0.1 1\n"),
               Contains("pose_left.txt:3:") && Contains("not unit"));
  }
  SECTION("a nearly unit quaternion is normalised") {
    write_text(pose_file, "0 0 0 0 0 0 1.0004\n0 0 0 0 0 0 1\n0 0 0 0 0 0 0.9996\n");
    const TartanAirDataset d(root);
    CHECK(d.frames()[0].T_world_cam->quaternion().norm() == Approx(1.0).margin(1e-15));
  }
  SECTION("no image folder") {
    std::filesystem::remove_all(root / "image_left");
    CHECK_THAT(error_of([&] { TartanAirDataset d(root); }), Contains("image_left"));
  }
  SECTION("no pose file: frames without ground truth, and a warning") {
    std::filesystem::remove(pose_file);
    const TartanAirDataset d(root);
    CHECK(d.size() == 3);
    CHECK_FALSE(d.has_ground_truth());
    CHECK_FALSE(d.warnings().empty());
  }
  SECTION("an image deleted after opening: load_image names it") {
    const TartanAirDataset d(root);
    std::filesystem::remove(root / "image_left" / "000001_left.png");
    CHECK_THAT(error_of([&] { (void)d.load_image(1); }), Contains("000001_left.png"));
  }
  SECTION("an image that is not an image") {
    const TartanAirDataset d(root);
    write_text(root / "image_left" / "000002_left.png", "not a png");
    CHECK_THAT(error_of([&] { (void)d.load_image(2); }), Contains("000002_left.png") && Contains("cannot read"));
  }
  SECTION("not a folder") {
    CHECK_THAT(error_of([&] { TartanAirDataset d(dir / "nothing"); }), Contains("nothing"));
  }
}

TEST_CASE("load_image follows ORB-SLAM3's Camera.RGB colour-order flag", "[io][dataset]") {
  TempDir dir;
  const auto root = dir / "seq";
  make_tartanair(root, {"0 0 0 0 0 0 1", "0 0 0 0 0 0 1"}, 16, 12);  // pixels are (B, G, R) = (10, 120, 240)
  write_gray_image(root / "image_left" / "000001_left.png", 16, 12, 77);
  write_text(root / "sequence.yaml", std::string(kSmallPinhole) + "Camera.RGB: 1\n");
  // RGB2GRAY on a BGR buffer weights B by 0.299: 0.299·10 + 0.587·120 + 0.114·240 = 100.79.
  CHECK(TartanAirDataset(root).load_image(0).at<std::uint8_t>(3, 4) == 101);
  write_text(root / "sequence.yaml", std::string(kSmallPinhole) + "Camera.RGB: 0\n");
  // BGR2GRAY: 0.114·10 + 0.587·120 + 0.299·240 = 143.34.
  const TartanAirDataset d(root);
  CHECK(d.load_image(0).at<std::uint8_t>(3, 4) == 143);
  const cv::Mat g = d.load_image(1);  // a grey file stays as it is
  CHECK(g.type() == CV_8UC1);
  CHECK(g.at<std::uint8_t>(0, 0) == 77);
}

// ---- EuRoC -----------------------------------------------------------------------------------------------------

namespace {

// A sensor.yaml as shipped with EuRoC (no %YAML directive, comments, Kalibr keys), resolution shrunk to 16x12.
const char* const kEurocSensor = R"(# General sensor definitions.
sensor_type: camera
comment: VI-Sensor cam0 (MT9M034)

# Sensor extrinsics wrt. the body-frame.
T_BS:
  cols: 4
  rows: 4
  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,
         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,
        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,
         0.0, 0.0, 0.0, 1.0]

# Camera specific definitions.
rate_hz: 20
resolution: [16, 12]
camera_model: pinhole
intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv
distortion_model: radial-tangential
distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
)";

constexpr TimestampNs kT0 = 1403636579763555584LL;
constexpr double kVel = 2.0;   // m/s along world x
constexpr double kRate = 0.5;  // rad/s about world z

SE3d euroc_body_at(TimestampNs t) {
  const double s = static_cast<double>(t - kT0) * 1e-9;
  return SE3d(yaw_z(kRate * s), Vec3d(kVel * s, 0.5, 1.0));
}

SE3d euroc_T_BS() {
  Mat4d m;
  m << 0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008, 0.0149672133247,
      0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949, 0, 0,
      0, 1;
  return SE3d(Eigen::Quaterniond(Mat3d(m.topLeftCorner<3, 3>())).normalized(), Vec3d(m.topRightCorner<3, 1>()));
}

/// Images at kT0 + k·50 ms (k = 0..4); ground truth every 10 ms from kT0 + 33 ms to kT0 + 183 ms.
void make_euroc(const std::filesystem::path& root) {
  const auto cam0 = root / "mav0" / "cam0";
  write_text(cam0 / "sensor.yaml", kEurocSensor);
  std::string csv = "#timestamp [ns],filename\n";
  for (int k = 0; k < 5; ++k) {
    const std::string name = std::to_string(kT0 + k * 50'000'000LL) + ".png";
    csv += std::to_string(kT0 + k * 50'000'000LL) + "," + name + "\n";
    write_gray_image(cam0 / "data" / name, 16, 12);
  }
  write_text(cam0 / "data.csv", csv);
  std::string gt =
      "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
      "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], "
      "b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n";
  for (int j = 0; j <= 15; ++j) {
    const TimestampNs t = kT0 + 33'000'000LL + j * 10'000'000LL;
    const SE3d T = euroc_body_at(t);
    const auto& q = T.quaternion();
    char buf[512];
    std::snprintf(buf, sizeof(buf), "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,2,0,0,0,0,0,0,0,0\n",
                  static_cast<long long>(t), T.translation().x(), T.translation().y(), T.translation().z(), q.w(),
                  q.x(), q.y(), q.z());
    gt += buf;
  }
  write_text(root / "mav0" / "state_groundtruth_estimate0" / "data.csv", gt);
}

}  // namespace

TEST_CASE("EuRoC: sensor.yaml, image list and interpolated ground truth", "[io][dataset][euroc]") {
  TempDir dir;
  const auto root = dir / "MH_01_easy";
  make_euroc(root);
  const EurocDataset d(root);
  CHECK(d.name() == "euroc:MH_01_easy");
  REQUIRE(d.size() == 5);
  const CameraCalibration& c = d.camera();
  CHECK((c.fx == 458.654 && c.fy == 457.296 && c.cx == 367.215 && c.cy == 248.375));
  CHECK(c.distortion == std::vector<double>{-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05});
  CHECK((c.width == 16 && c.height == 12 && c.fps == 20.0));
  CHECK(d.frames()[3].t_ns == kT0 + 150'000'000LL);
  CHECK(d.frames()[3].image_path == root / "mav0" / "cam0" / "data" / (std::to_string(kT0 + 150'000'000LL) + ".png"));
  CHECK(d.load_image(4).type() == CV_8UC1);

  // Frame 0 lies 33 ms before the first ground-truth sample: no pose (and a warning).
  CHECK_FALSE(d.frames()[0].T_world_cam.has_value());
  CHECK_FALSE(d.warnings().empty());
  // Frames 1-3 are interpolated between samples 10 ms apart: exact for this constant-velocity, constant-rate motion.
  for (std::size_t i = 1; i <= 3; ++i) {
    REQUIRE(d.frames()[i].T_world_cam.has_value());
    const SE3d expected = euroc_body_at(d.frames()[i].t_ns) * euroc_T_BS();
    CHECK(max_abs_diff(*d.frames()[i].T_world_cam, expected) < 1e-9);
  }
  // Frame 4 is 17 ms after the last sample: the nearest sample is used.
  REQUIRE(d.frames()[4].T_world_cam.has_value());
  CHECK(max_abs_diff(*d.frames()[4].T_world_cam, euroc_body_at(kT0 + 183'000'000LL) * euroc_T_BS()) < 1e-9);
  // The mav0 folder itself opens the same sequence.
  CHECK(EurocDataset(root / "mav0").size() == 5);
}

TEST_CASE("EuRoC: bad input is a clear error", "[io][dataset][euroc]") {
  TempDir dir;
  const auto root = dir / "V1_01";
  make_euroc(root);
  const auto cam0 = root / "mav0" / "cam0";
  const auto csv = cam0 / "data.csv";
  const auto gt = root / "mav0" / "state_groundtruth_estimate0" / "data.csv";
  const auto open = [&] { EurocDataset d(root); };
  const std::string a = std::to_string(kT0) + "," + std::to_string(kT0) + ".png\n";
  const std::string b = std::to_string(kT0 + 50'000'000LL) + "," + std::to_string(kT0 + 50'000'000LL) + ".png\n";
  SECTION("duplicate timestamps") {
    write_text(csv, "#timestamp [ns],filename\n" + a + a);
    CHECK_THAT(error_of(open), Contains("data.csv:3:") && Contains("duplicate"));
  }
  SECTION("unsorted timestamps") {
    write_text(csv, "#timestamp [ns],filename\n" + b + a);
    CHECK_THAT(error_of(open), Contains("data.csv:3:") && Contains("not increasing"));
  }
  SECTION("a seconds time where nanoseconds belong") {
    write_text(csv, "#timestamp [ns],filename\n1403636579.76,x.png\n");
    CHECK_THAT(error_of(open), Contains("data.csv:2:") && Contains("timestamp"));
  }
  SECTION("a truncated line") {
    write_text(csv, "#timestamp [ns],filename\n" + a + std::to_string(kT0 + 50'000'000LL) + "\n");
    CHECK_THAT(error_of(open), Contains("data.csv:3:"));
  }
  SECTION("an empty image list") {
    write_text(csv, "#timestamp [ns],filename\n");
    CHECK_THAT(error_of(open), Contains("data.csv") && Contains("no images"));
  }
  SECTION("a listed image that does not exist") {
    write_text(csv, "#timestamp [ns],filename\n" + a + b + std::to_string(kT0 + 99'000'000LL) + ",gone.png\n");
    CHECK_THAT(error_of(open), Contains("gone.png") && Contains("does not exist"));
  }
  SECTION("a ground-truth line with NaN") {
    write_text(gt, "#timestamp,...\n" + std::to_string(kT0) + ",0,0,nan,1,0,0,0\n");
    CHECK_THAT(error_of(open), Contains("state_groundtruth_estimate0") && Contains(":2:") && Contains("p_z"));
  }
  SECTION("a ground-truth line with too few fields") {
    write_text(gt, std::to_string(kT0) + ",0,0,0,1,0,0\n");
    CHECK_THAT(error_of(open), Contains(":1:") && Contains("at least 8"));
  }
  SECTION("a ground-truth quaternion far from unit") {
    write_text(gt, std::to_string(kT0) + ",0,0,0,0.5,0,0,0\n");
    CHECK_THAT(error_of(open), Contains(":1:") && Contains("not unit"));
  }
  SECTION("ground-truth timestamps not increasing") {
    write_text(gt, std::to_string(kT0 + 5) + ",0,0,0,1,0,0,0\n" + std::to_string(kT0) + ",0,0,0,1,0,0,0\n");
    CHECK_THAT(error_of(open), Contains(":2:") && Contains("not increasing"));
  }
  SECTION("an empty ground-truth file") {
    write_text(gt, "# nothing\n");
    CHECK_THAT(error_of(open), Contains("no poses"));
  }
  SECTION("sensor.yaml with a string intrinsic") {
    write_text(cam0 / "sensor.yaml", "intrinsics: [458.654, abc, 367.215, 248.375]\nresolution: [16, 12]\n"
                                     "T_BS:\n  cols: 4\n  rows: 4\n  data: [1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1]\n");
    CHECK_THAT(error_of(open), Contains("sensor.yaml") && Contains("'intrinsics'"));
  }
  SECTION("sensor.yaml with three intrinsics") {
    write_text(cam0 / "sensor.yaml", "intrinsics: [458.654, 1, 367.215]\nresolution: [16, 12]\n"
                                     "T_BS:\n  cols: 4\n  rows: 4\n  data: [1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1]\n");
    CHECK_THAT(error_of(open), Contains("'intrinsics'") && Contains("expected 4"));
  }
  SECTION("sensor.yaml without T_BS") {
    write_text(cam0 / "sensor.yaml", "intrinsics: [458.654, 1, 367.215, 3]\nresolution: [16, 12]\n");
    CHECK_THAT(error_of(open), Contains("'T_BS'") && Contains("missing"));
  }
  SECTION("a settings file replaces sensor.yaml's camera, T_BS still applies") {
    write_text(dir / "euroc.yaml", kSmallPinhole);
    const EurocDataset d(root, dir / "euroc.yaml");
    CHECK(d.camera().fx == 100.0);
    CHECK(max_abs_diff(*d.frames()[1].T_world_cam, euroc_body_at(d.frames()[1].t_ns) * euroc_T_BS()) < 1e-9);
  }
}

// ---- TUM -------------------------------------------------------------------------------------------------------

namespace {

const char* const kTumStamps[] = {"1305031102.175304", "1305031102.211214", "1305031102.243211"};
constexpr TimestampNs kTumNs[] = {1305031102175304000LL, 1305031102211214000LL, 1305031102243211000LL};

void make_tum(const std::filesystem::path& root, int w = 640, int h = 480) {
  std::string rgb = "# color images\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n";
  for (const char* s : kTumStamps) {
    rgb += std::string(s) + " rgb/" + s + ".png\n";
    write_image(root / "rgb" / (std::string(s) + ".png"), w, h);
  }
  write_text(root / "rgb.txt", rgb);
  // Ground truth every 10 ms with 4 decimals, as the benchmark ships it; moving 1 m/s along x.
  std::string gt = "# ground truth trajectory\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp tx ty tz qx qy qz qw\n";
  for (int j = 0; j < 10; ++j) {
    const double t = 1305031102.17 + 0.01 * j;
    char buf[128];
    std::snprintf(buf, sizeof(buf), "%.4f %.4f 0.6266 1.6575 0.0 0.0 0.0 1.0\n", t, 0.01 * j);
    gt += buf;
  }
  write_text(root / "groundtruth.txt", gt);
}

}  // namespace

TEST_CASE("TUM: rgb.txt, the freiburg camera by folder name, ground truth", "[io][dataset][tum]") {
  TempDir dir;
  const auto root = dir / "rgbd_dataset_freiburg1_xyz";
  make_tum(root);
  const TumDataset d(root);
  REQUIRE(d.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) CHECK(d.frames()[i].t_ns == kTumNs[i]);
  CHECK(d.frames()[1].image_path == root / "rgb" / "1305031102.211214.png");
  CHECK((d.camera().fx == 517.306408 && d.camera().cy == 255.313989));
  CHECK(d.camera().distortion == std::vector<double>{0.262383, -0.953104, -0.005358, 0.002628, 1.163314});
  REQUIRE(d.frames()[0].T_world_cam.has_value());
  // 1305031102.175304 lies between samples .1700 (x = 0) and .1800 (x = 0.01): x = 0.005304 by interpolation.
  CHECK(d.frames()[0].T_world_cam->translation().x() == Approx(0.005304).margin(1e-9));
  CHECK(d.load_image(2).type() == CV_8UC1);

  CHECK(tum_freiburg_from_name("rgbd_dataset_freiburg2_desk") == 2);
  CHECK(tum_freiburg_from_name("fr3_office") == 3);
  CHECK(tum_freiburg_from_name("my_sequence") == 0);
  CHECK(tum_rgbd_camera(3).distortion.empty());
  CHECK_THROWS_AS(tum_rgbd_camera(4), Error);
}

TEST_CASE("TUM: bad input is a clear error", "[io][dataset][tum]") {
  TempDir dir;
  SECTION("a folder that names no Kinect and no settings") {
    make_tum(dir / "my_sequence");
    CHECK_THAT(error_of([&] { TumDataset d(dir / "my_sequence"); }), Contains("my_sequence") && Contains("freiburg"));
    write_text(dir / "s.yaml", kSmallPinhole);
    make_tum(dir / "my_small", 16, 12);
    CHECK(TumDataset(dir / "my_small", dir / "s.yaml").camera().fx == 100.0);
  }
  const auto root = dir / "rgbd_dataset_freiburg3_long";
  make_tum(root);
  const auto open = [&] { TumDataset d(root); };
  SECTION("a double-parsed-looking timestamp with garbage") {
    write_text(root / "rgb.txt", "1305031102.175304s rgb/1305031102.175304.png\n");
    CHECK_THAT(error_of(open), Contains("rgb.txt:1:") && Contains("timestamp"));
  }
  SECTION("three fields") {
    write_text(root / "rgb.txt", "# c\n1305031102.175304 rgb/1305031102.175304.png extra\n");
    CHECK_THAT(error_of(open), Contains("rgb.txt:2:") && Contains("3 fields"));
  }
  SECTION("duplicate timestamps") {
    write_text(root / "rgb.txt", "1305031102.175304 rgb/1305031102.175304.png\n1305031102.175304 rgb/1305031102.211214.png\n");
    CHECK_THAT(error_of(open), Contains("rgb.txt:2:") && Contains("duplicate"));
  }
  SECTION("an empty list") {
    write_text(root / "rgb.txt", "");
    CHECK_THAT(error_of(open), Contains("rgb.txt") && Contains("no images"));
  }
  SECTION("no rgb.txt") {
    std::filesystem::remove(root / "rgb.txt");
    CHECK_THAT(error_of(open), Contains("rgb.txt"));
  }
  SECTION("ground truth with inf") {
    write_text(root / "groundtruth.txt", "1305031102.17 0 0 0 0 0 0 1\n1305031102.18 inf 0 0 0 0 0 1\n");
    CHECK_THAT(error_of(open), Contains("groundtruth.txt:2:") && Contains("tx"));
  }
  SECTION("ground truth with a truncated line") {
    write_text(root / "groundtruth.txt", "1305031102.17 0 0 0 0 0 0 1\n1305031102.18 0 0\n");
    CHECK_THAT(error_of(open), Contains("groundtruth.txt:2:") && Contains("8 fields"));
  }
  SECTION("ground truth with a zero quaternion") {
    write_text(root / "groundtruth.txt", "1305031102.17 0 0 0 0 0 0 0\n");
    CHECK_THAT(error_of(open), Contains("groundtruth.txt:1:") && Contains("not unit"));
  }
  SECTION("ground truth out of order") {
    write_text(root / "groundtruth.txt", "1305031102.18 0 0 0 0 0 0 1\n1305031102.17 0 0 0 0 0 0 1\n");
    CHECK_THAT(error_of(open), Contains("groundtruth.txt:2:"));
  }
  SECTION("ground truth far from the images: frames keep no pose") {
    write_text(root / "groundtruth.txt", "1305031000.0 0 0 0 0 0 0 1\n");
    const TumDataset d(root);
    CHECK_FALSE(d.has_ground_truth());
  }
}

// ---- KITTI -----------------------------------------------------------------------------------------------------

namespace {

const char* const kKittiCalib =
    "P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n"
    "P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n";

/// dataset/sequences/05 with 3 frames 20×10, and dataset/poses/05.txt.
std::filesystem::path make_kitti(const std::filesystem::path& top) {
  const auto root = top / "dataset" / "sequences" / "05";
  for (std::size_t i = 0; i < 3; ++i) write_gray_image(root / "image_0" / frame_name("%06zu.png", i), 20, 10);
  write_text(root / "times.txt", "0.000000e+00\n1.036224e-01\n2.072448e-01\n");
  write_text(root / "calib.txt", kKittiCalib);
  const Mat3d R = yaw_z(0.3).toRotationMatrix();
  char row[512];
  std::snprintf(row, sizeof(row), "%.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e\n", R(0, 0), R(0, 1),
                R(0, 2), 1.5, R(1, 0), R(1, 1), R(1, 2), -2.0, R(2, 0), R(2, 1), R(2, 2), 3.25);
  write_text(top / "dataset" / "poses" / "05.txt",
             "1.000000e+00 9.043680e-12 2.326809e-11 5.551115e-17 9.043683e-12 1.000000e+00 2.392370e-10 "
             "3.330669e-16 2.326810e-11 2.392370e-10 9.999999e-01 -4.440892e-16\n"
             "1 0 0 0 0 1 0 0 0 0 1 0.8\n" +
                 std::string(row));
  return root;
}

}  // namespace

TEST_CASE("KITTI: times, calib.txt P0, image size, poses", "[io][dataset][kitti]") {
  TempDir dir;
  const auto root = make_kitti(dir.path());
  const KittiDataset d(root);
  CHECK(d.name() == "kitti:05");
  REQUIRE(d.size() == 3);
  CHECK(d.frames()[1].t_ns == 103622400);
  CHECK(d.frames()[2].t_ns == 207244800);
  const CameraCalibration& c = d.camera();
  CHECK((c.fx == 718.856 && c.fy == 718.856 && c.cx == 607.1928 && c.cy == 185.2157));
  CHECK((c.width == 20 && c.height == 10));  // from the first image
  CHECK(c.fps == 10.0);
  REQUIRE(d.has_ground_truth());
  CHECK(d.frames()[1].T_world_cam->translation().z() == 0.8);
  CHECK(max_abs_diff(*d.frames()[2].T_world_cam, SE3d(yaw_z(0.3), Vec3d(1.5, -2.0, 3.25))) < 1e-8);
  CHECK(d.load_image(0).cols == 20);
}

TEST_CASE("KITTI: bad input is a clear error", "[io][dataset][kitti]") {
  TempDir dir;
  const auto root = make_kitti(dir.path());
  const auto poses = dir / "dataset" / "poses" / "05.txt";
  const auto open = [&] { KittiDataset d(root); };
  SECTION("fewer times than images") {
    write_text(root / "times.txt", "0.0\n0.1\n");
    CHECK_THAT(error_of(open), Contains("times.txt") && Contains("2 times") && Contains("3 images"));
  }
  SECTION("times not increasing") {
    write_text(root / "times.txt", "0.0\n0.2\n0.1\n");
    CHECK_THAT(error_of(open), Contains("times.txt:3:"));
  }
  SECTION("a NaN time") {
    write_text(root / "times.txt", "0.0\nnan\n0.2\n");
    CHECK_THAT(error_of(open), Contains("times.txt:2:"));
  }
  SECTION("no P0 line") {
    write_text(root / "calib.txt", "P1: 1 2 3\n");
    CHECK_THAT(error_of(open), Contains("calib.txt") && Contains("P0"));
  }
  SECTION("a short P0 line") {
    write_text(root / "calib.txt", "P0: 1 0 2 0 0 1 3\n");
    CHECK_THAT(error_of(open), Contains("calib.txt:1:") && Contains("12 numbers"));
  }
  SECTION("a pose row of 11 numbers") {
    write_text(poses, "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n1 0 0 0 0 1 0 0 0 0 1 0\n");
    CHECK_THAT(error_of(open), Contains("05.txt:2:") && Contains("12 numbers"));
  }
  SECTION("a pose that is not a rotation") {
    write_text(poses, "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n");
    CHECK_THAT(error_of(open), Contains("05.txt:3:") && Contains("rotation"));
  }
  SECTION("fewer poses than images") {
    write_text(poses, "1 0 0 0 0 1 0 0 0 0 1 0\n");
    CHECK_THAT(error_of(open), Contains("05.txt") && Contains("1 poses") && Contains("3 images"));
  }
  SECTION("poses.txt in the folder is taken first") {
    write_text(root / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 7\n1 0 0 0 0 1 0 0 0 0 1 8\n1 0 0 0 0 1 0 0 0 0 1 9\n");
    CHECK(KittiDataset(root).frames()[2].T_world_cam->translation().z() == 9.0);
  }
}

// ---- UZH-FPV ---------------------------------------------------------------------------------------------------

namespace {

const char* const kUzhSettings = R"(%YAML:1.0
Camera.type: "KannalaBrandt8"
Camera.fx: 278.66723066149086
Camera.fy: 278.48991409740296
Camera.cx: 319.75221200593535
Camera.cy: 241.96858910358173
Camera.k1: -0.013721808247486035
Camera.k2: 0.020727425669427896
Camera.k3: -0.012786476702685545
Camera.k4: 0.0025242267320687625
Camera.width: 16
Camera.height: 12
Camera.fps: 30.0
Tbc: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [0, 0, 1, 0.1, -1, 0, 0, 0.2, 0, -1, 0, 0.3, 0, 0, 0, 1]
)";

void make_uzh(const std::filesystem::path& root) {
  write_text(root / "left_images.txt",
             "# id timestamp image_name\n0 1540822804.117669 img/image_0_0.png\n1 1540822804.151011 img/image_0_1.png\n");
  write_gray_image(root / "img" / "image_0_0.png", 16, 12);
  write_gray_image(root / "img" / "image_0_1.png", 16, 12);
  write_text(root / "groundtruth.txt",
             "# timestamp tx ty tz qx qy qz qw\n1540822804.117669 1 2 3 0 0 0 1\n1540822804.151011 2 2 3 0 0 0 1\n");
}

}  // namespace

TEST_CASE("UZH-FPV: fisheye settings, image list, IMU ground truth through Tbc", "[io][dataset][uzh_fpv]") {
  TempDir dir;
  const auto root = dir / "indoor_forward_3_snapdragon";
  make_uzh(root);
  write_text(dir / "uzh.yaml", kUzhSettings);
  const UzhFpvDataset d(root, dir / "uzh.yaml");
  REQUIRE(d.size() == 2);
  CHECK(d.camera().model == CameraCalibration::Model::kannala_brandt);
  CHECK(d.camera().distortion.size() == 4);
  CHECK(d.frames()[1].t_ns == 1540822804151011000LL);
  CHECK(d.frames()[1].image_path == root / "img" / "image_0_1.png");
  REQUIRE(d.settings().T_body_cam.has_value());
  const SE3d T_imu_cam = *d.settings().T_body_cam;
  CHECK(max_abs_diff(*d.frames()[0].T_world_cam, SE3d(Eigen::Quaterniond::Identity(), Vec3d(1, 2, 3)) * T_imu_cam) <
        1e-12);
  CHECK(d.frames()[0].T_world_cam->translation().x() == Approx(1.1));
  CHECK(d.load_image(1).rows == 12);
}

TEST_CASE("UZH-FPV: bad input is a clear error", "[io][dataset][uzh_fpv]") {
  TempDir dir;
  const auto root = dir / "seq";
  make_uzh(root);
  write_text(dir / "uzh.yaml", kUzhSettings);
  const auto open = [&] { UzhFpvDataset d(root, dir / "uzh.yaml"); };
  SECTION("no settings") { CHECK_THAT(error_of([&] { UzhFpvDataset d(root); }), Contains("settings file is required")); }
  SECTION("settings without Tbc: identity, with a warning") {
    write_text(root / "sequence.yaml", std::string(kSmallPinhole));
    const UzhFpvDataset d(root);
    CHECK(d.frames()[0].T_world_cam->translation().x() == 1.0);
    bool warned = false;
    for (const auto& w : d.warnings()) warned = warned || w.find("Tbc") != std::string::npos;
    CHECK(warned);
  }
  SECTION("a non-integer id") {
    write_text(root / "left_images.txt", "0.5 1540822804.117669 img/image_0_0.png\n");
    CHECK_THAT(error_of(open), Contains("left_images.txt:1:") && Contains("id"));
  }
  SECTION("a missing image") {
    write_text(root / "left_images.txt", "0 1540822804.117669 img/image_0_0.png\n1 1540822804.2 img/nope.png\n");
    CHECK_THAT(error_of(open), Contains("nope.png"));
  }
  SECTION("timestamps going back") {
    write_text(root / "left_images.txt", "0 1540822804.2 img/image_0_0.png\n1 1540822804.1 img/image_0_1.png\n");
    CHECK_THAT(error_of(open), Contains("left_images.txt:2:") && Contains("not increasing"));
  }
  SECTION("a ground-truth quaternion of norm 1.01") {
    write_text(root / "groundtruth.txt", "1540822804.117669 1 2 3 0 0 0 1.01\n");
    CHECK_THAT(error_of(open), Contains("groundtruth.txt:1:") && Contains("not unit"));
  }
}

// ---- image folder ----------------------------------------------------------------------------------------------

TEST_CASE("Image folder: sorted png/jpg, times from fps, settings required", "[io][dataset][image_folder]") {
  TempDir dir;
  const auto root = dir / "shots";
  write_gray_image(root / "b.jpg", 16, 12);
  write_gray_image(root / "a.png", 16, 12);
  write_gray_image(root / "c.PNG", 16, 12);
  write_text(root / "notes.txt", "not an image");
  CHECK_THAT(error_of([&] { ImageFolderDataset d(root); }), Contains("settings file") && Contains("shots"));
  write_text(dir / "cam.yaml", std::string(kSmallPinhole) + "Camera.fps: 25\n");
  const ImageFolderDataset d(root, dir / "cam.yaml");
  REQUIRE(d.size() == 3);
  CHECK(d.frames()[0].image_path.filename() == "a.png");
  CHECK(d.frames()[1].image_path.filename() == "b.jpg");
  CHECK(d.frames()[2].image_path.filename() == "c.PNG");
  CHECK(d.frames()[2].t_ns == 80'000'000);
  CHECK_FALSE(d.has_ground_truth());
  CHECK(d.load_image(1).type() == CV_8UC1);
  // Settings without a size: it comes from the first image.
  write_text(dir / "nosize.yaml", "%YAML:1.0\nCamera.fx: 100\nCamera.fy: 100\nCamera.cx: 8\nCamera.cy: 6\n");
  const ImageFolderDataset d2(root, dir / "nosize.yaml");
  CHECK((d2.camera().width == 16 && d2.camera().height == 12));
  // An empty folder.
  std::filesystem::create_directories(dir / "empty");
  CHECK_THAT(error_of([&] { ImageFolderDataset e(dir / "empty", dir / "cam.yaml"); }), Contains("no images"));
}

// ---- open_dataset ----------------------------------------------------------------------------------------------

TEST_CASE("open_dataset detects every format and type-erases the reader", "[io][dataset][open]") {
  TempDir dir;
  make_tartanair(dir / "tartan", {"0 0 0 0 0 0 1"});
  make_euroc(dir / "euroc");
  make_tum(dir / "rgbd_dataset_freiburg2_xyz");
  const auto kitti = make_kitti(dir / "kitti");
  make_uzh(dir / "uzh");
  write_text(dir / "uzh" / "sequence.yaml", kUzhSettings);
  write_gray_image(dir / "folder" / "0001.png", 16, 12);
  write_text(dir / "folder" / "sequence.yaml", kSmallPinhole);

  const struct {
    std::filesystem::path root;
    DatasetFormat format;
    std::size_t frames;
  } cases[] = {{dir / "tartan", DatasetFormat::tartanair, 1},
               {dir / "euroc", DatasetFormat::euroc, 5},
               {dir / "rgbd_dataset_freiburg2_xyz", DatasetFormat::tum, 3},
               {kitti, DatasetFormat::kitti, 3},
               {dir / "uzh", DatasetFormat::uzh_fpv, 2},
               {dir / "folder", DatasetFormat::image_folder, 1}};
  for (const auto& c : cases) {
    INFO(c.root.string());
    CHECK(detect_dataset_format(c.root) == c.format);
    const AnyDataset d = open_dataset(c.root);
    CHECK(d.format() == c.format);
    CHECK(d.size() == c.frames);
    CHECK(d.frames().size() == c.frames);
    CHECK(d.load_image(0).type() == CV_8UC1);
    CHECK(d.camera().fx > 0.0);
    CHECK(d.name().rfind(std::string(c.format == DatasetFormat::image_folder ? "images" : to_string(c.format)), 0) == 0);
    CHECK(parse_dataset_format(to_string(c.format)) == c.format);
    // Naming the format explicitly gives the same.
    CHECK(open_dataset(c.root, to_string(c.format)).size() == c.frames);
  }
  CHECK(std::holds_alternative<EurocDataset>(open_dataset(dir / "euroc").variant()));
  CHECK(open_dataset(dir / "rgbd_dataset_freiburg2_xyz").camera().fx == 520.908620);
  // An explicit settings file reaches the reader.
  write_text(dir / "s.yaml", std::string(kSmallPinhole) + "Camera.fps: 2\n");
  CHECK(open_dataset(dir / "folder", "image_folder", dir / "s.yaml").camera().fps == 2.0);

  CHECK_THAT(error_of([&] { (void)open_dataset(dir / "tartan", "bogus"); }), Contains("bogus"));
  std::filesystem::create_directories(dir / "nothing_here");
  CHECK_THAT(error_of([&] { (void)open_dataset(dir / "nothing_here"); }), Contains("nothing_here"));
  CHECK_THAT(error_of([&] { (void)open_dataset(dir / "does_not_exist"); }), Contains("does_not_exist"));
  // A format named against the layout fails with the reader's own error, not a crash.
  CHECK_THAT(error_of([&] { (void)open_dataset(dir / "tartan", "kitti"); }), Contains("calib.txt"));
}

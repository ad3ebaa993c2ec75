// SPDX-License-Identifier: BSD-3-Clause
// Tests of io/settings.hpp: both ORB-SLAM3 settings formats, validation, warnings, and the 1.0 writer round trip.
#include <catch2/catch.hpp>

#include <string>

#include "fixtures.hpp"
#include "flowslam/io/settings.hpp"

using flowslam::CameraCalibration;
using flowslam::read_settings;
using flowslam::Settings;
using flowslam::testing::error_of;
using flowslam::testing::TempDir;
using flowslam::testing::write_text;
using Catch::Matchers::Contains;

namespace {

// ORB-SLAM3's Examples/Monocular/EuRoC.yaml in the old format (values of the EuRoC cam0 calibration).
const char* const kOldEuroc = R"(%YAML:1.0

#--------------------------------------------------------------------------------------------
# Camera Parameters. Adjust them!
#--------------------------------------------------------------------------------------------
Camera.type: "PinHole"

# Camera calibration and distortion parameters (OpenCV)
Camera.fx: 458.654
Camera.fy: 457.296
Camera.cx: 367.215
Camera.cy: 248.375

Camera.k1: -0.28340811
Camera.k2: 0.07395907
Camera.p1: 0.00019359
Camera.p2: 1.76187114e-05

Camera.width: 752
Camera.height: 480

# Camera frames per second
Camera.fps: 20.0

# Color order of the images (0: BGR, 1: RGB. It is ignored if images are grayscale)
Camera.RGB: 1

ORBextractor.nFeatures: 1000
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7

Viewer.KeyFrameSize: 0.05
Viewer.KeyFrameLineWidth: 1
Viewer.GraphLineWidth: 0.9
Viewer.PointSize: 2
Viewer.CameraSize: 0.08
Viewer.CameraLineWidth: 3
Viewer.ViewpointX: 0
Viewer.ViewpointY: -0.7
Viewer.ViewpointZ: -1.8
Viewer.ViewpointF: 500
)";

// A File.version 1.0 TUM-VI-like fisheye file.
const char* const kV1Fisheye = R"(%YAML:1.0
File.version: "1.0"

Camera.type: "KannalaBrandt8"
Camera1.fx: 190.97847715128717
Camera1.fy: 190.9733070521226
Camera1.cx: 254.93170605935475
Camera1.cy: 256.8974428996504
Camera1.k1: 0.0034823894022493434
Camera1.k2: 0.0007150348452162257
Camera1.k3: -0.0020532361418706202
Camera1.k4: 0.00020293673591811182

Camera.width: 512
Camera.height: 512
Camera.newWidth: 256
Camera.newHeight: 256
Camera.fps: 20
Camera.RGB: 0

IMU.T_b_c1: !!opencv-matrix
   rows: 4
   cols: 4
   dt: f
   data: [-0.99952504,  0.00750192, -0.02989013,  0.04557484,
           0.02961534, -0.03439736, -0.99896935, -0.07116180,
          -0.00852233, -0.99938008,  0.03415885, -0.04468125,
           0.0, 0.0, 0.0, 1.0]
IMU.NoiseGyro: 0.004

ORBextractor.nFeatures: 1500
ORBextractor.scaleFactor: 1.25
ORBextractor.nLevels: 6
ORBextractor.iniThFAST: 25
ORBextractor.minThFAST: 9

Viewer.KeyFrameSize: 0.05
)";

std::string with_key(const std::string& base, const std::string& line) { return base + line + "\n"; }

}  // namespace

TEST_CASE("read_settings: the old ORB-SLAM3 format", "[io][settings]") {
  TempDir dir;
  write_text(dir / "EuRoC.yaml", kOldEuroc);
  const Settings s = read_settings(dir / "EuRoC.yaml");
  const CameraCalibration& c = s.camera;
  CHECK(c.model == CameraCalibration::Model::pinhole_radtan);
  CHECK(c.fx == 458.654);
  CHECK(c.fy == 457.296);
  CHECK(c.cx == 367.215);
  CHECK(c.cy == 248.375);
  CHECK(c.distortion == std::vector<double>{-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05});
  CHECK(c.width == 752);
  CHECK(c.height == 480);
  CHECK(c.fps == 20.0);
  CHECK(c.rgb);
  CHECK_FALSE(c.new_width.has_value());
  CHECK(s.orb == flowslam::OrbExtractorSettings{});
  CHECK_FALSE(s.T_body_cam.has_value());
  CHECK(s.warnings.empty());  // Viewer.* keys are accepted silently
  CHECK(s.source == dir / "EuRoC.yaml");
}

TEST_CASE("read_settings: File.version 1.0 with a KannalaBrandt8 camera", "[io][settings]") {
  TempDir dir;
  write_text(dir / "v1.yaml", kV1Fisheye);
  const Settings s = read_settings(dir / "v1.yaml");
  const CameraCalibration& c = s.camera;
  CHECK(c.model == CameraCalibration::Model::kannala_brandt);
  CHECK(c.fx == 190.97847715128717);
  CHECK(c.cy == 256.8974428996504);
  REQUIRE(c.distortion.size() == 4);
  CHECK(c.distortion[3] == 0.00020293673591811182);
  CHECK(c.width == 512);
  CHECK(c.new_width == 256);
  CHECK(c.new_height == 256);
  CHECK(c.fps == 20.0);
  CHECK_FALSE(c.rgb);
  CHECK(s.orb.n_features == 1500);
  CHECK(s.orb.scale_factor == 1.25);
  CHECK(s.orb.n_levels == 6);
  CHECK(s.orb.ini_th_fast == 25);
  CHECK(s.orb.min_th_fast == 9);
  REQUIRE(s.T_body_cam.has_value());
  CHECK(s.T_body_cam->translation().x() == Approx(0.04557484).margin(1e-7));
  CHECK(s.T_body_cam->rotation_matrix()(0, 0) == Approx(-0.99952504).margin(1e-6));
  // The IMU key is ORB-SLAM3's but unused by flowslam: accepted, reported.
  REQUIRE(s.warnings.size() == 1);
  CHECK_THAT(s.warnings[0], Contains("IMU.NoiseGyro"));
}

TEST_CASE("read_settings: defaults are ORB-SLAM3's", "[io][settings]") {
  TempDir dir;
  write_text(dir / "min.yaml", "%YAML:1.0\nCamera.fx: 320\nCamera.fy: 320\nCamera.cx: 320\nCamera.cy: 240\n");
  const Settings s = read_settings(dir / "min.yaml");
  CHECK(s.camera.fx == 320.0);  // an integer is a fine number
  CHECK(s.camera.model == CameraCalibration::Model::pinhole_radtan);
  CHECK(s.camera.distortion.empty());
  CHECK(s.camera.width == 0);  // not given: the dataset reader takes it from the first image
  CHECK(s.camera.fps == 30.0);
  CHECK(s.camera.rgb);
  CHECK(s.orb.n_features == 1000);
  CHECK(s.orb.scale_factor == 1.2);
  CHECK(s.orb.n_levels == 8);
  CHECK(s.orb.ini_th_fast == 20);
  CHECK(s.orb.min_th_fast == 7);
  CHECK(read_settings(dir / "min.yaml", 10.0).camera.fps == 10.0);  // TartanAir's default
}

TEST_CASE("read_settings: the %YAML directive is optional and k3 is optional", "[io][settings]") {
  TempDir dir;
  write_text(dir / "s.yaml",
             "Camera.fx: 1.5\nCamera.fy: 2.5\nCamera.cx: 3\nCamera.cy: 4\nCamera.k1: 0.1\nCamera.k2: 0.2\n"
             "Camera.p1: 0.3\nCamera.p2: 0.4\nCamera.k3: 0.5\n");
  const Settings s = read_settings(dir / "s.yaml");
  CHECK(s.camera.distortion == std::vector<double>{0.1, 0.2, 0.3, 0.4, 0.5});
}

TEST_CASE("read_settings: unknown keys are accepted whatever their type, and reported", "[io][settings]") {
  TempDir dir;
  write_text(dir / "u.yaml", with_key(with_key(with_key(kOldEuroc, "MyTool.speed: fast"), "Foo: [1, 2, 3]"),
                                      "ThDepth: 35.0"));
  const Settings s = read_settings(dir / "u.yaml");
  REQUIRE(s.warnings.size() == 3);
  std::string all;
  for (const auto& w : s.warnings) all += w + "\n";
  CHECK_THAT(all, Contains("unknown key 'MyTool.speed'") && Contains("unknown key 'Foo'") &&
                      Contains("'ThDepth' is an ORB-SLAM3 key"));
  CHECK_THAT(all, Contains("u.yaml"));
}

TEST_CASE("read_settings: wrong types and values name the file and the key", "[io][settings]") {
  TempDir dir;
  const auto path = dir / "bad.yaml";
  const auto err = [&](const std::string& text) {
    write_text(path, text);
    return error_of([&] { (void)read_settings(path); });
  };
  const std::string head = "%YAML:1.0\n";
  const std::string cam = "Camera.fx: 320\nCamera.fy: 320\nCamera.cx: 320\nCamera.cy: 240\n";

  SECTION("a string for fx") {
    const auto e = err(head + "Camera.fx: abc\nCamera.fy: 320\nCamera.cx: 320\nCamera.cy: 240\n");
    CHECK_THAT(e, Contains("bad.yaml") && Contains("'Camera.fx'") && Contains("expected a number") && Contains("abc"));
  }
  SECTION("the error gives the line of the key") {
    CHECK_THAT(err(head + "# comment\nCamera.fx: 320\nCamera.fy: [1]\nCamera.cx: 320\nCamera.cy: 240\n"),
               Contains("bad.yaml', line 4: key 'Camera.fy'") && Contains("sequence"));
  }
  SECTION("a key given twice") {
    CHECK_THAT(err(head + cam + "Camera.fx: 321\n"), Contains("'Camera.fx'") && Contains("more than once"));
  }
  SECTION("an integer beyond 32 bits (cv::FileStorage would wrap it)") {
    CHECK_THAT(err(head + cam + "ORBextractor.nFeatures: 99999999999\n"),
               Contains("'ORBextractor.nFeatures'") && Contains("out of range"));
    CHECK_THAT(err(head + "Camera.fx: 99999999999\nCamera.fy: 320\nCamera.cx: 320\nCamera.cy: 240\n"),
               Contains("'Camera.fx'") && Contains("out of range"));
  }
  SECTION("a number with trailing garbage (OpenCV refuses the file)") {
    CHECK_THAT(err(head + "Camera.fx: 320.0abc\nCamera.fy: 320\nCamera.cx: 320\nCamera.cy: 240\n"),
               Contains("bad.yaml") && Contains("not valid YAML"));
  }
  SECTION("a quoted number for cy") {
    CHECK_THAT(err(head + "Camera.fx: 320\nCamera.fy: 320\nCamera.cx: 320\nCamera.cy: \"240\"\n"),
               Contains("'Camera.cy'") && Contains("string"));
  }
  SECTION("a non-positive focal length") {
    CHECK_THAT(err(head + "Camera.fx: -320\nCamera.fy: 320\nCamera.cx: 320\nCamera.cy: 240\n"),
               Contains("'Camera.fx'") && Contains("> 0"));
  }
  SECTION("a missing required key") {
    CHECK_THAT(err(head + "Camera.fx: 320\nCamera.cx: 320\nCamera.cy: 240\n"),
               Contains("bad.yaml") && Contains("'Camera.fy'") && Contains("missing"));
  }
  SECTION("File.version 1.0 with old-style intrinsics gets a hint") {
    CHECK_THAT(err(head + "File.version: \"1.0\"\n" + cam),
               Contains("'Camera1.fx'") && Contains("missing") && Contains("Camera1.*"));
  }
  SECTION("an unknown File.version") {
    CHECK_THAT(err(head + "File.version: \"2.0\"\n" + cam), Contains("'File.version'") && Contains("2.0"));
  }
  SECTION("a negative nFeatures") {
    CHECK_THAT(err(head + cam + "ORBextractor.nFeatures: -5\n"),
               Contains("'ORBextractor.nFeatures'") && Contains("-5"));
  }
  SECTION("a real nFeatures") {
    CHECK_THAT(err(head + cam + "ORBextractor.nFeatures: 1000.5\n"),
               Contains("'ORBextractor.nFeatures'") && Contains("expected an integer"));
  }
  SECTION("a scale factor of 1") {
    CHECK_THAT(err(head + cam + "ORBextractor.scaleFactor: 1.0\n"), Contains("'ORBextractor.scaleFactor'"));
  }
  SECTION("minThFAST above iniThFAST") {
    CHECK_THAT(err(head + cam + "ORBextractor.iniThFAST: 10\nORBextractor.minThFAST: 12\n"),
               Contains("'ORBextractor.minThFAST'"));
  }
  SECTION("an unknown camera type") {
    CHECK_THAT(err(head + "Camera.type: \"Rectified\"\n" + cam), Contains("'Camera.type'") && Contains("Rectified"));
  }
  SECTION("an infinite fps") {
    CHECK_THAT(err(head + cam + "Camera.fps: .inf\n"), Contains("'Camera.fps'") && Contains("finite"));
  }
  SECTION("a zero fps") {
    CHECK_THAT(err(head + cam + "Camera.fps: 0\n"), Contains("'Camera.fps'"));
  }
  SECTION("Camera.RGB out of range") {
    CHECK_THAT(err(head + cam + "Camera.RGB: 2\n"), Contains("'Camera.RGB'"));
  }
  SECTION("k2 without k1") {
    CHECK_THAT(err(head + cam + "Camera.k2: 0.1\n"), Contains("'Camera.k2'") && Contains("without"));
  }
  SECTION("k1 without the rest of radtan") {
    CHECK_THAT(err(head + cam + "Camera.k1: 0.1\nCamera.k2: 0.1\n"), Contains("'Camera.p1'") && Contains("missing"));
  }
  SECTION("KannalaBrandt8 without k4") {
    CHECK_THAT(err(head + "Camera.type: \"KannalaBrandt8\"\n" + cam + "Camera.k1: 0\nCamera.k2: 0\nCamera.k3: 0\n"),
               Contains("'Camera.k4'"));
  }
  SECTION("width without height") {
    CHECK_THAT(err(head + cam + "Camera.width: 640\n"), Contains("'Camera.height'"));
  }
  SECTION("newWidth without newHeight") {
    CHECK_THAT(err(head + cam + "Camera.width: 640\nCamera.height: 480\nCamera.newWidth: 320\n"),
               Contains("'Camera.newHeight'"));
  }
  SECTION("a width given as a real") {
    CHECK_THAT(err(head + cam + "Camera.width: 640.5\nCamera.height: 480\n"), Contains("'Camera.width'"));
  }
  SECTION("a Tbc that is not a rotation") {
    CHECK_THAT(err(head + cam + "Tbc: !!opencv-matrix\n  rows: 4\n  cols: 4\n  dt: d\n  data: [2,0,0,0, 0,1,0,0, "
                                "0,0,1,0, 0,0,0,1]\n"),
               Contains("'Tbc'") && Contains("rotation"));
  }
  SECTION("a Tbc with a bad last row") {
    CHECK_THAT(err(head + cam + "Tbc: !!opencv-matrix\n  rows: 4\n  cols: 4\n  dt: d\n  data: [1,0,0,0, 0,1,0,0, "
                                "0,0,1,0, 0,0,1,1]\n"),
               Contains("'Tbc'") && Contains("last row"));
  }
  SECTION("a Tbc that is a number") {
    CHECK_THAT(err(head + cam + "Tbc: 3\n"), Contains("'Tbc'") && Contains("4x4"));
  }
  SECTION("both Tbc and IMU.T_b_c1") {
    const std::string m = "!!opencv-matrix\n  rows: 4\n  cols: 4\n  dt: d\n  data: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]\n";
    CHECK_THAT(err(head + cam + "Tbc: " + m + "IMU.T_b_c1: " + m), Contains("'IMU.T_b_c1'"));
  }
}

TEST_CASE("read_settings: unreadable files are clear errors", "[io][settings]") {
  TempDir dir;
  CHECK_THAT(error_of([&] { (void)read_settings(dir / "nope.yaml"); }), Contains("nope.yaml"));
  write_text(dir / "empty.yaml", "\n  \n");
  CHECK_THAT(error_of([&] { (void)read_settings(dir / "empty.yaml"); }), Contains("empty.yaml") && Contains("empty"));
  write_text(dir / "broken.yaml", "%YAML:1.0\nCamera.fx: [1, 2\nCamera.fy: {\n");
  CHECK_THAT(error_of([&] { (void)read_settings(dir / "broken.yaml"); }), Contains("broken.yaml"));
  write_text(dir / "list.yaml", "%YAML:1.0\n- 1\n- 2\n");
  CHECK_THAT(error_of([&] { (void)read_settings(dir / "list.yaml"); }), Contains("list.yaml"));
}

TEST_CASE("write_settings writes File.version 1.0 that reads back equal", "[io][settings]") {
  TempDir dir;
  Settings s;
  SECTION("pinhole with k3, an odd fps and awkward numbers") {
    s.camera.model = CameraCalibration::Model::pinhole_radtan;
    s.camera.fx = 458.654;
    s.camera.fy = 1.0 / 3.0;
    s.camera.cx = 367.21500000000003;
    s.camera.cy = -0.0;
    s.camera.distortion = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 1e-300};
    s.camera.width = 752;
    s.camera.height = 480;
    s.camera.fps = 29.97;
    s.camera.rgb = false;
    s.orb = flowslam::OrbExtractorSettings{2000, 1.1, 12, 30, 5};
  }
  SECTION("fisheye with resize and a camera-to-body transform") {
    s.camera.model = CameraCalibration::Model::kannala_brandt;
    s.camera.fx = 190.97847715128717;
    s.camera.fy = 190.9733070521226;
    s.camera.cx = 254.93170605935475;
    s.camera.cy = 256.8974428996504;
    s.camera.distortion = {0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 2e-4};
    s.camera.width = 512;
    s.camera.height = 512;
    s.camera.new_width = 256;
    s.camera.new_height = 200;
    s.camera.fps = 10.0;
    s.T_body_cam = flowslam::SE3d::exp((flowslam::Vec6d() << 0.1, -0.2, 0.3, 0.4, -0.5, 0.6).finished());
  }
  SECTION("no distortion") {
    s.camera.fx = s.camera.fy = 320.0;
    s.camera.cx = 320.0;
    s.camera.cy = 240.0;
    s.camera.width = 640;
    s.camera.height = 480;
  }
  const auto path = dir / "sequence.yaml";
  flowslam::write_settings(path, s);
  const Settings r = read_settings(path);
  CHECK(r.camera == s.camera);
  CHECK(r.orb == s.orb);
  CHECK(r.warnings.empty());
  REQUIRE(r.T_body_cam.has_value() == s.T_body_cam.has_value());
  if (s.T_body_cam) CHECK((r.T_body_cam->matrix() - s.T_body_cam->matrix()).cwiseAbs().maxCoeff() < 1e-14);
  // And the file says what ORB-SLAM3 expects to see.
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK_THAT(text, Contains("%YAML:1.0") && Contains("File.version: \"1.0\"") && Contains("Camera1.fx: "));
}

TEST_CASE("write_settings refuses what it cannot write", "[io][settings]") {
  TempDir dir;
  Settings s;
  s.camera.fx = s.camera.fy = 100.0;
  s.camera.width = s.camera.height = 10;
  s.camera.distortion = {0.1, 0.2};
  CHECK_THAT(error_of([&] { flowslam::write_settings(dir / "a.yaml", s); }), Contains("distortion"));
  s.camera.distortion.clear();
  s.camera.fx = 0.0;
  CHECK_THAT(error_of([&] { flowslam::write_settings(dir / "a.yaml", s); }), Contains("fx"));
  s.camera.fx = 100.0;
  CHECK_THAT(error_of([&] { flowslam::write_settings(dir / "no" / "such" / "dir" / "a.yaml", s); }),
             Contains("a.yaml"));
}

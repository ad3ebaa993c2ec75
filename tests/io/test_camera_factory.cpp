// SPDX-License-Identifier: BSD-3-Clause
// Settings calibrations become the right camera model, resized as ORB-SLAM3 does.
#include <catch2/catch.hpp>

#include "flowslam/io/camera_factory.hpp"

using namespace flowslam;

TEST_CASE("a PinHole calibration becomes a PinholeRadtan with its coefficients", "[io][camera]") {
  CameraCalibration c;
  c.width = 752;
  c.height = 480;
  c.fx = 458.654;
  c.fy = 457.296;
  c.cx = 367.215;
  c.cy = 248.375;
  c.distortion = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};  // EuRoC cam0
  const AnyCamera cam = make_camera(c);
  REQUIRE(cam.holds<PinholeRadtan>());
  const auto* p = cam.get_if<PinholeRadtan>();
  CHECK(p->fx() == c.fx);
  CHECK(p->params()[4] == c.distortion[0]);
  CHECK(p->params()[8] == 0.0);  // k3 absent
  CHECK(cam.width() == 752);

  c.new_width = 376;
  c.new_height = 240;
  const AnyCamera half = make_camera(c);
  CHECK(half.width() == 376);
  CHECK(half.get_if<PinholeRadtan>()->fx() == Approx(c.fx / 2));
  CHECK(make_camera(c, CameraResize::original).width() == 752);
}

TEST_CASE("a KannalaBrandt8 calibration becomes a KannalaBrandt", "[io][camera]") {
  CameraCalibration c;
  c.model = CameraCalibration::Model::kannala_brandt;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 278.66;
  c.cx = 319.75;
  c.cy = 241.96;
  c.distortion = {-0.0137, 0.0204, -0.0106, 0.0010};  // UZH-FPV-like equidistant
  const AnyCamera cam = make_camera(c);
  REQUIRE(cam.holds<KannalaBrandt>());
  CHECK(cam.get_if<KannalaBrandt>()->params()[7] == c.distortion[3]);
}

TEST_CASE("impossible calibrations are errors", "[io][camera][bad-input]") {
  CameraCalibration c;
  c.fx = c.fy = 320;
  c.cx = 320;
  c.cy = 240;
  REQUIRE_THROWS_WITH(make_camera(c), Catch::Contains("image size"));
  c.width = 640;
  c.height = 480;
  c.distortion = {0.1, 0.2, 0.3};
  REQUIRE_THROWS_WITH(make_camera(c), Catch::Contains("4 or 5 distortion coefficients"));
  c.model = CameraCalibration::Model::kannala_brandt;
  REQUIRE_THROWS_WITH(make_camera(c), Catch::Contains("4 distortion coefficients"));
}

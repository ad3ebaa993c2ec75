// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io: from a settings-file calibration (plain data) to a geometry camera model.
#pragma once

#include <string>

#include "flowslam/core/error.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/io/settings.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Which image size make_camera describes.
enum class CameraResize {
  as_settings,  ///< ORB-SLAM3: `Camera.newWidth/newHeight`, when given, resize the images and scale the intrinsics
  original,     ///< the calibration's own size
};

/// The camera model of a calibration: PinholeRadtan for "PinHole" (k1 k2 p1 p2 [k3]), KannalaBrandt for
/// "KannalaBrandt8" (k1..k4). Throws flowslam::Error when the size is unknown (0) or the distortion has the wrong
/// number of coefficients.
[[nodiscard]] inline AnyCamera make_camera(const CameraCalibration& c, CameraResize resize = CameraResize::as_settings) {
  if (c.width <= 0 || c.height <= 0) {
    throw Error("camera calibration without an image size: set Camera.width/height (or read it from the first image)");
  }
  const auto coefficient = [&](std::size_t i) { return i < c.distortion.size() ? c.distortion[i] : 0.0; };
  const auto finish = [&](const auto& camera) -> AnyCamera {
    if (resize == CameraResize::as_settings && c.new_width && c.new_height) {
      return camera.resized(*c.new_width, *c.new_height);
    }
    return camera;
  };
  switch (c.model) {
    case CameraCalibration::Model::pinhole_radtan:
      if (c.distortion.size() != 0 && c.distortion.size() != 4 && c.distortion.size() != 5) {
        throw Error("a PinHole camera takes 4 or 5 distortion coefficients (k1 k2 p1 p2 [k3]), got " +
                    std::to_string(c.distortion.size()));
      }
      return finish(PinholeRadtan(c.width, c.height, c.fx, c.fy, c.cx, c.cy,
                                  {coefficient(0), coefficient(1), coefficient(2), coefficient(3), coefficient(4)}));
    case CameraCalibration::Model::kannala_brandt:
      if (c.distortion.size() != 4) {
        throw Error("a KannalaBrandt8 camera takes 4 distortion coefficients (k1..k4), got " +
                    std::to_string(c.distortion.size()));
      }
      return finish(KannalaBrandt(c.width, c.height, c.fx, c.fy, c.cx, c.cy,
                                  {coefficient(0), coefficient(1), coefficient(2), coefficient(3)}));
  }
  throw Error("unknown camera model");
}

FLOWSLAM_END_NAMESPACE

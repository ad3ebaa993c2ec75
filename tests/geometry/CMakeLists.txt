# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_geometry
  SOURCES test_camera.cpp
  LIBS flowslam::opencv flowslam::ceres)

# SPDX-License-Identifier: BSD-3-Clause
# flowslam::ceres only for <ceres/jet.h>: the camera tests push ceres::Jet through project().
flowslam_add_test(test_geometry
  SOURCES test_camera.cpp test_triangulation.cpp test_two_view.cpp test_pnp.cpp
  LIBS flowslam::opencv flowslam::ceres)

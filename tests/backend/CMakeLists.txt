# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_backend
  SOURCES test_reprojection_cost.cpp test_ceres_backend.cpp
  LIBS flowslam::ceres)

# SPDX-License-Identifier: BSD-3-Clause
# Lie groups (SO3, SE3, Sim3) and the numeric-Jacobian kit; Ceres only for ceres::Jet in the tests.
flowslam_add_test(test_lie
  SOURCES test_so3.cpp test_se3.cpp test_sim3.cpp test_numeric_jacobian.cpp
  LIBS flowslam::ceres)

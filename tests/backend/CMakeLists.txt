# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_backend
  SOURCES test_reprojection_cost.cpp test_ceres_backend.cpp
  LIBS flowslam::ceres)
flowslam_add_test(test_loop_geometry
  SOURCES test_sim3_solver.cpp test_sim3_alignment.cpp test_pose_graph.cpp
  LIBS flowslam::ceres)

# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_eval
  SOURCES test_reference_values.cpp test_evaluation.cpp test_trajectory_io.cpp
  LIBS flowslam::core)

# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_eval
  SOURCES test_reference_values.cpp test_evaluation.cpp test_trajectory_io.cpp test_cli.cpp
  LIBS flowslam::core)
if(TARGET flowslam_eval)
  target_compile_definitions(test_eval PRIVATE FLOWSLAM_EVAL_EXE="$<TARGET_FILE:flowslam_eval>")
  add_dependencies(test_eval flowslam_eval)
endif()

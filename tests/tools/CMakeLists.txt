# SPDX-License-Identifier: BSD-3-Clause
# Tests of the command-line tools' outputs (the committed vocabulary of tools/flowslam_vocabulary).
flowslam_add_test(test_tools_vocabulary SOURCES test_vocabulary_model.cpp LIBS flowslam::opencv)
# flowslam_study's table logic (tools/flowslam_study/study_tables.hpp) on hand-made runs.
flowslam_add_test(test_tools_study SOURCES test_study_tables.cpp LIBS flowslam::flowslam)
# The trainer's PyTorch code (tools/training/test_flowgru.py): skipped (exit 77) where python3-torch is absent.
if(EXISTS /usr/bin/python3)
  add_test(NAME training_lookup_matches_reference
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/training/test_flowgru.py)
  set_tests_properties(training_lookup_matches_reference PROPERTIES SKIP_RETURN_CODE 77 LABELS training)
endif()

# SPDX-License-Identifier: BSD-3-Clause
# Tests of the command-line tools' outputs (the committed vocabulary of tools/flowslam_vocabulary).
flowslam_add_test(test_tools_vocabulary SOURCES test_vocabulary_model.cpp LIBS flowslam::opencv)
# flowslam_study's table logic (tools/flowslam_study/study_tables.hpp) on hand-made runs.
flowslam_add_test(test_tools_study SOURCES test_study_tables.cpp LIBS flowslam::flowslam)

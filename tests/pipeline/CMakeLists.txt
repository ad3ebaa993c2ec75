# SPDX-License-Identifier: BSD-3-Clause
# The monocular pipeline (issue #4): initializer, synthetic and real-data integration, determinism, threading,
# fisheye, bad input, resized cameras, the policy concepts.
flowslam_add_test(test_pipeline
  SOURCES test_concepts.cpp test_initializer.cpp test_synthetic.cpp test_real_data.cpp
  LIBS flowslam::flowslam)
target_compile_definitions(test_pipeline PRIVATE
  FLOWSLAM_VOCABULARY_PATH="${PROJECT_SOURCE_DIR}/models/vocabulary/flowslam_orb_k10_L5.bin")

# Loop closing (issue 7): database query, Sim(3) searches, stop/resume, loops on easy_07 / indoor_forward_easy.
flowslam_add_test(test_loop_closing
  SOURCES test_loop_closing.cpp
  LIBS flowslam::flowslam)
target_compile_definitions(test_loop_closing PRIVATE
  FLOWSLAM_VOCABULARY_PATH="${PROJECT_SOURCE_DIR}/models/vocabulary/flowslam_orb_k10_L5.bin")

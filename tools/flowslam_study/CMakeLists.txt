# SPDX-License-Identifier: BSD-3-Clause
# flowslam_study: every preset on every sequence of a suite, the paper's Tables I–III (docs/study.md).
add_executable(flowslam_study main.cpp)
target_link_libraries(flowslam_study PRIVATE flowslam::flowslam flowslam_warnings flowslam_timing)  # Table III timings
target_compile_definitions(flowslam_study PRIVATE
  FLOWSLAM_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/models/vocabulary/flowslam_orb_k10_L5.bin"
  FLOWSLAM_DEFAULT_FLOW_WEIGHTS="${PROJECT_SOURCE_DIR}/models/flow/flowgru_s.safetensors"
  FLOWSLAM_DEFAULT_DROID_FNET="${FLOWSLAM_DEFAULT_DATA_DIR}/weights/droid_encoders/droid_fnet.safetensors")
install(TARGETS flowslam_study)

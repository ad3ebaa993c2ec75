# SPDX-License-Identifier: BSD-3-Clause
# flowslam_run: runs a preset on a sequence.
add_executable(flowslam_run main.cpp)
target_link_libraries(flowslam_run PRIVATE flowslam::flowslam flowslam_warnings flowslam_timing)  # Table III timings
target_compile_definitions(flowslam_run PRIVATE
  FLOWSLAM_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/models/vocabulary/flowslam_orb_k10_L5.bin")
install(TARGETS flowslam_run)
target_compile_definitions(flowslam_run PRIVATE
  FLOWSLAM_DEFAULT_FLOW_WEIGHTS="${PROJECT_SOURCE_DIR}/models/flow/flowgru_s.safetensors"
  FLOWSLAM_DEFAULT_DROID_FNET="${FLOWSLAM_DEFAULT_DATA_DIR}/weights/droid_encoders/droid_fnet.safetensors")

# SPDX-License-Identifier: BSD-3-Clause
# flowslam_flow: FlowGRU / DIS flow of an image pair, and the accuracy table on a TartanAir flow set (docs/flow.md).
add_executable(flowslam_flow main.cpp)
# Timings (ms_per_pair) are measured with the same flags as the benchmarks (flowslam_timing).
target_link_libraries(flowslam_flow PRIVATE flowslam::opencv flowslam_warnings flowslam_timing)
target_compile_definitions(flowslam_flow PRIVATE
  FLOWSLAM_FLOW_DEFAULT_WEIGHTS="${PROJECT_SOURCE_DIR}/models/flow/flowgru_s.safetensors"
  FLOWSLAM_DEFAULT_DROID_FNET="${FLOWSLAM_DEFAULT_DATA_DIR}/weights/droid_encoders/droid_fnet.safetensors")
install(TARGETS flowslam_flow)

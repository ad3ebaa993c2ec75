# SPDX-License-Identifier: BSD-3-Clause
# flowslam_flow: FlowGRU / DIS flow of an image pair, and the accuracy table on a TartanAir flow set (docs/flow.md).
add_executable(flowslam_flow main.cpp)
target_link_libraries(flowslam_flow PRIVATE flowslam::opencv flowslam_warnings)
target_compile_definitions(flowslam_flow PRIVATE
  FLOWSLAM_FLOW_DEFAULT_WEIGHTS="${PROJECT_SOURCE_DIR}/models/flow/flowgru_s.safetensors")
# Timings (ms_per_pair) are measured with the same flags as the benchmarks.
if(FLOWSLAM_NATIVE_ARCH)
  # -Wno-maybe-uninitialized: GCC 12 false positive inside avx512fintrin.h (_mm512_undefined_ps) reached via Eigen.
  target_compile_options(flowslam_flow PRIVATE -march=native -Wno-maybe-uninitialized)
endif()
install(TARGETS flowslam_flow)

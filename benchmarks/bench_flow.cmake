# SPDX-License-Identifier: BSD-3-Clause
# bench_flow: FlowGRUNet / DIS / Eigen GEMM speed, and the PyTorch timing of the same network (docs/flow.md).
flowslam_add_benchmark(bench_flow SOURCES bench_flow.cpp LIBS flowslam::opencv)
target_compile_definitions(bench_flow PRIVATE
  FLOWSLAM_FLOW_WEIGHTS="${PROJECT_SOURCE_DIR}/models/flow/flowgru_s.safetensors"
  FLOWSLAM_FLOW_TORCH_SCRIPT="${PROJECT_SOURCE_DIR}/tools/flowslam_flow/bench_flowgru_torch.py")

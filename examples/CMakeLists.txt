# SPDX-License-Identifier: BSD-3-Clause
# Examples are the only place (with tools/) that links opencv_imgcodecs directly.
add_executable(flowslam_demo_eval evaluation_demo.cpp)
target_link_libraries(flowslam_demo_eval PRIVATE flowslam::opencv flowslam_warnings)
# flowslam_demo: the README's main demo (the three presets on the built-in synthetic sequence, Table I/III rows).
add_executable(flowslam_demo slam_demo.cpp)
target_link_libraries(flowslam_demo PRIVATE flowslam::flowslam flowslam_warnings)
target_compile_definitions(flowslam_demo PRIVATE
  FLOWSLAM_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/models/vocabulary/flowslam_orb_k10_L5.bin"
  FLOWSLAM_DEFAULT_FLOW_WEIGHTS="${PROJECT_SOURCE_DIR}/models/flow/flowgru_s.safetensors")

# The three presets on a dataset folder: one program, three preset types (examples/orbslam3_*.cpp).
foreach(_flowslam_example orbslam3_mono orbslam3_of orbslam3_of_u)
  add_executable(${_flowslam_example} ${_flowslam_example}.cpp)
  target_link_libraries(${_flowslam_example} PRIVATE flowslam::flowslam flowslam_warnings)
  target_compile_definitions(${_flowslam_example} PRIVATE
    FLOWSLAM_EXAMPLE_VOCABULARY="${PROJECT_SOURCE_DIR}/models/vocabulary/flowslam_orb_k10_L5.bin"
    FLOWSLAM_EXAMPLE_FLOW_WEIGHTS="${PROJECT_SOURCE_DIR}/models/flow/flowgru_s.safetensors")
endforeach()

# SPDX-License-Identifier: BSD-3-Clause
# Examples are the only place (with tools/) that links opencv_imgcodecs directly.
add_executable(flowslam_demo_eval evaluation_demo.cpp)
target_link_libraries(flowslam_demo_eval PRIVATE flowslam::opencv flowslam_warnings)
# flowslam_demo: the README's main demo (the OrbSlam3 preset on the built-in synthetic sequence).
add_executable(flowslam_demo slam_demo.cpp)
target_link_libraries(flowslam_demo PRIVATE flowslam::flowslam flowslam_warnings)
target_compile_definitions(flowslam_demo PRIVATE
  FLOWSLAM_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/models/vocabulary/flowslam_orb_k10_L5.bin")

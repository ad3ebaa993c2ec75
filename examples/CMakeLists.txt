# SPDX-License-Identifier: BSD-3-Clause
# Examples are the only place (with tools/) that links opencv_imgcodecs directly.
add_executable(flowslam_demo_eval evaluation_demo.cpp)
target_link_libraries(flowslam_demo_eval PRIVATE flowslam::opencv flowslam_warnings)

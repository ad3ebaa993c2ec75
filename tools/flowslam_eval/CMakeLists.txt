# SPDX-License-Identifier: BSD-3-Clause
add_executable(flowslam_eval main.cpp)
target_link_libraries(flowslam_eval PRIVATE flowslam::opencv flowslam_warnings)
install(TARGETS flowslam_eval)

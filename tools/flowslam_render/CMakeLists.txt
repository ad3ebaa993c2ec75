# SPDX-License-Identifier: BSD-3-Clause
# flowslam_render: writes synthetic sequences (sim/) in TartanAir's folder format.
add_executable(flowslam_render main.cpp)
target_link_libraries(flowslam_render PRIVATE flowslam::opencv flowslam_warnings)
install(TARGETS flowslam_render RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

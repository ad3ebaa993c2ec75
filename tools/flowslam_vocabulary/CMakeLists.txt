# SPDX-License-Identifier: BSD-3-Clause
# flowslam_vocabulary: trains a DBoW2-style ORB vocabulary (features/vocabulary.hpp) on synthetic and real images.
add_executable(flowslam_vocabulary main.cpp)
target_link_libraries(flowslam_vocabulary PRIVATE flowslam::opencv flowslam_warnings)
install(TARGETS flowslam_vocabulary RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

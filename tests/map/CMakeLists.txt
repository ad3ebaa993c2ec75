# SPDX-License-Identifier: BSD-3-Clause
# Map unit tests on hand-built keyframes and points (observations, replacement, descriptors, covisibility, tree).
flowslam_add_test(test_map SOURCES test_map.cpp LIBS flowslam::opencv)

# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_core SOURCES test_core.cpp LIBS flowslam::core)

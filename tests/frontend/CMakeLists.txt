# SPDX-License-Identifier: BSD-3-Clause
# Front-end tests: one executable; add further source files to this list.
set(FLOWSLAM_FRONTEND_TEST_SOURCES
  test_orb_matcher.cpp
  test_flow_association.cpp
)
flowslam_add_test(test_frontend SOURCES ${FLOWSLAM_FRONTEND_TEST_SOURCES} LIBS flowslam::opencv)

# The flow presets end to end (Ceres through pipeline/presets.hpp).
flowslam_add_test(test_flow_frontend SOURCES test_flow_presets.cpp LIBS flowslam::flowslam)

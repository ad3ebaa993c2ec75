# SPDX-License-Identifier: BSD-3-Clause
# Front-end tests: one executable; add further source files to this list.
set(FLOWSLAM_FRONTEND_TEST_SOURCES
  test_orb_matcher.cpp
)
flowslam_add_test(test_frontend SOURCES ${FLOWSLAM_FRONTEND_TEST_SOURCES} LIBS flowslam::opencv)

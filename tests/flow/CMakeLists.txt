# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_flow
  SOURCES test_flow_field.cpp test_lookup.cpp test_flow_gru.cpp test_dis_flow.cpp test_flow_no_alloc.cpp
    test_edge_aware_fill.cpp
  LIBS flowslam::opencv)

# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_sim SOURCES test_sim.cpp test_sim_render.cpp test_sim_sequence.cpp test_sim_oracle.cpp LIBS flowslam::opencv)

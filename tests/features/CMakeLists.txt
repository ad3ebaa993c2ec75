# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_features SOURCES test_descriptor.cpp test_quadtree.cpp test_feature_grid.cpp
  test_fast_cells.cpp test_orb_extractor.cpp test_orb_invariance.cpp test_vocabulary.cpp LIBS flowslam::opencv)

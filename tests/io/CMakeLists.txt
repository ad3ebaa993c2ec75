# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_io
  SOURCES test_parse.cpp test_settings.cpp test_datasets.cpp test_real_data.cpp test_camera_factory.cpp
  LIBS flowslam::opencv)

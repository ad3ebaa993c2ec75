# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_nn
  SOURCES test_conv2d.cpp test_layers.cpp test_convgru.cpp test_correlation.cpp test_safetensors.cpp
          test_basic_encoder.cpp test_no_alloc.cpp test_thread_pool.cpp
  LIBS flowslam::core)

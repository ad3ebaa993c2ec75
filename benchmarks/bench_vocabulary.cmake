# SPDX-License-Identifier: BSD-3-Clause
# bench_vocabulary: load time of the committed vocabulary (models/vocabulary) and transform time of 1000 descriptors.
flowslam_add_benchmark(bench_vocabulary SOURCES bench_vocabulary.cpp LIBS flowslam::opencv)
target_compile_definitions(bench_vocabulary PRIVATE FLOWSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

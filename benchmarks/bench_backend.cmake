# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_benchmark(bench_backend SOURCES bench_backend.cpp LIBS flowslam::ceres)

# SPDX-License-Identifier: BSD-3-Clause
# A project outside flowslam that uses the installed headers: configure with
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<flowslam install prefix>
cmake_minimum_required(VERSION 3.21)
project(flowslam_consumer LANGUAGES CXX)

find_package(flowslam 0.1 CONFIG REQUIRED)

add_executable(flowslam_consumer main.cpp)
# flowslam::core needs Eigen only; flowslam::opencv, flowslam::ceres and flowslam::flowslam bring the rest.
target_link_libraries(flowslam_consumer PRIVATE flowslam::flowslam)

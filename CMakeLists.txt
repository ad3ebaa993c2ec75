# SPDX-License-Identifier: BSD-3-Clause
cmake_minimum_required(VERSION 3.21)

# The version lives in include/flowslam/version.hpp (the headers must compile without CMake).
file(STRINGS include/flowslam/version.hpp _flowslam_version_line REGEX "define FLOWSLAM_VERSION_STRING")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" _flowslam_version "${_flowslam_version_line}")
project(flowslam VERSION ${_flowslam_version} LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(FLOWSLAM_BUILD_TESTS "Build the Catch2 test suite" ${PROJECT_IS_TOP_LEVEL})
option(FLOWSLAM_BUILD_EXAMPLES "Build the example programs" ${PROJECT_IS_TOP_LEVEL})
option(FLOWSLAM_BUILD_TOOLS "Build the command-line programs (flowslam_eval, flowslam_render, ...)" ${PROJECT_IS_TOP_LEVEL})
option(FLOWSLAM_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(FLOWSLAM_WERROR "Treat warnings as errors in flowslam's own targets" OFF)
option(FLOWSLAM_NATIVE_ARCH "Compile the programs that measure speed (benchmarks, flowslam_flow, flowslam_run, flowslam_study) with -march=native, as ORB-SLAM3 builds" OFF)

if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# ---- dependencies (Debian bookworm packages) --------------------------------------------------
if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()
if(NOT TARGET opencv_core)
  find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d video calib3d ximgproc)
endif()
if(NOT TARGET Ceres::ceres)
  find_package(Ceres 2.1 REQUIRED)
endif()

# ---- the header-only targets -------------------------------------------------------------------
add_library(flowslam_core INTERFACE)
add_library(flowslam::core ALIAS flowslam_core)
target_include_directories(flowslam_core INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(flowslam_core INTERFACE cxx_std_20)
target_link_libraries(flowslam_core INTERFACE Eigen3::Eigen)

add_library(flowslam_opencv INTERFACE)
add_library(flowslam::opencv ALIAS flowslam_opencv)
target_link_libraries(flowslam_opencv INTERFACE flowslam_core
  opencv_core opencv_imgproc opencv_imgcodecs opencv_features2d opencv_video opencv_calib3d opencv_ximgproc)

add_library(flowslam_ceres INTERFACE)
add_library(flowslam::ceres ALIAS flowslam_ceres)
target_link_libraries(flowslam_ceres INTERFACE flowslam_core Ceres::ceres)

add_library(flowslam_all INTERFACE)
set_target_properties(flowslam_all PROPERTIES EXPORT_NAME flowslam)
add_library(flowslam::flowslam ALIAS flowslam_all)
target_link_libraries(flowslam_all INTERFACE flowslam_core flowslam_opencv flowslam_ceres)

# Warnings for flowslam's own programs, never exported to consumers.
add_library(flowslam_warnings INTERFACE)
target_compile_options(flowslam_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
  $<$<BOOL:${FLOWSLAM_WERROR}>:-Werror>)

# -march=native for the programs whose timings are reported (FLOWSLAM_NATIVE_ARCH), never for the tests or consumers.
# -Wno-maybe-uninitialized: GCC 12 false positive inside avx512fintrin.h (_mm512_undefined_ps) reached via Eigen.
add_library(flowslam_timing INTERFACE)
if(FLOWSLAM_NATIVE_ARCH)
  target_compile_options(flowslam_timing INTERFACE -march=native $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
endif()

# ---- install + package config ------------------------------------------------------------------
install(DIRECTORY include/flowslam DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS flowslam_core flowslam_opencv flowslam_ceres flowslam_all EXPORT flowslamTargets)
install(EXPORT flowslamTargets NAMESPACE flowslam:: DESTINATION ${CMAKE_INSTALL_DATADIR}/flowslam/cmake)
configure_package_config_file(cmake/flowslamConfig.cmake.in
  ${PROJECT_BINARY_DIR}/flowslamConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/flowslam/cmake)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/flowslamConfigVersion.cmake
  COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/flowslamConfig.cmake ${PROJECT_BINARY_DIR}/flowslamConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/flowslam/cmake)

# Real data for tests and benchmarks: $FLOWSLAM_DATA at run time, else ../shared/data beside the source.
get_filename_component(FLOWSLAM_DEFAULT_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)

if(FLOWSLAM_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(FLOWSLAM_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(FLOWSLAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FLOWSLAM_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

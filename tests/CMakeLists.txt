# SPDX-License-Identifier: BSD-3-Clause
find_package(Catch2 2 REQUIRED)
include(Catch)

# One Catch2 main, compiled once and shared by every test executable.
add_library(flowslam_test_main OBJECT main.cpp)
target_link_libraries(flowslam_test_main PUBLIC Catch2::Catch2)
target_compile_features(flowslam_test_main PUBLIC cxx_std_20)

# flowslam_add_test(NAME SOURCES... [LIBS ...]): one executable per module, each TEST_CASE a CTest test.
function(flowslam_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES} $<TARGET_OBJECTS:flowslam_test_main>)
  target_link_libraries(${name} PRIVATE Catch2::Catch2 flowslam_warnings ${ARG_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_FUNCTION_LIST_DIR})
  target_compile_definitions(${name} PRIVATE
    FLOWSLAM_DEFAULT_DATA_DIR="${FLOWSLAM_DEFAULT_DATA_DIR}"
    FLOWSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # -w NoTests: a discovered name that matches no test case (e.g. one cut at a ";", CMake's list separator) fails
  # instead of passing with "No tests ran".
  catch_discover_tests(${name} EXTRA_ARGS -w NoTests PROPERTIES ENVIRONMENT "FLOWSLAM_BINARY_DIR=${PROJECT_BINARY_DIR}")
endfunction()

# One folder per module; FLOWSLAM_TEST_MODULES selects a subset (e.g. -DFLOWSLAM_TEST_MODULES="eval;io").
set(FLOWSLAM_TEST_MODULES "core;lie;geometry;io;eval;sim;consumer;nn;features;backend;frontend;map;pipeline;flow;tools;compile_fail" CACHE STRING "Test folders to build")
foreach(module IN LISTS FLOWSLAM_TEST_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

# SPDX-License-Identifier: BSD-3-Clause
flowslam_add_test(test_core SOURCES test_core.cpp LIBS flowslam::core)

# The umbrella header compiles straight from the source tree with only -I include and the dependencies' include
# paths (no CMake target, no generated header).
add_test(NAME umbrella_header_compiles_from_source_tree
  COMMAND ${CMAKE_CXX_COMPILER} -std=c++20 -fsyntax-only -x c++ -I${PROJECT_SOURCE_DIR}/include
    "-I$<JOIN:$<TARGET_PROPERTY:Eigen3::Eigen,INTERFACE_INCLUDE_DIRECTORIES>,;-I>"
    "-I$<JOIN:$<TARGET_PROPERTY:opencv_core,INTERFACE_INCLUDE_DIRECTORIES>,;-I>"
    ${CMAKE_CURRENT_SOURCE_DIR}/umbrella.cpp
  COMMAND_EXPAND_LISTS)

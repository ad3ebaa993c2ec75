# SPDX-License-Identifier: BSD-3-Clause
# Command-line programs; each folder is one program.
foreach(program IN ITEMS flowslam_eval flowslam_render flowslam_vocabulary flowslam_flow flowslam_run flowslam_study)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${program}/CMakeLists.txt)
    add_subdirectory(${program})
  endif()
endforeach()

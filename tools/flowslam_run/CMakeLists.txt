# SPDX-License-Identifier: BSD-3-Clause
# flowslam_run: runs a preset on a sequence.
add_executable(flowslam_run main.cpp)
target_link_libraries(flowslam_run PRIVATE flowslam::flowslam flowslam_warnings)
file(GLOB _flowslam_vocabularies ${PROJECT_SOURCE_DIR}/models/vocabulary/*.bin)
if(_flowslam_vocabularies)
  list(GET _flowslam_vocabularies 0 _flowslam_vocabulary)
  target_compile_definitions(flowslam_run PRIVATE FLOWSLAM_DEFAULT_VOCABULARY="${_flowslam_vocabulary}")
endif()
install(TARGETS flowslam_run)

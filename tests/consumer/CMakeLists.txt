# SPDX-License-Identifier: BSD-3-Clause
# Installs flowslam into a scratch prefix, then configures, builds and runs examples/consumer against it
# with find_package(flowslam CONFIG REQUIRED): the way users include the headers in another project.
add_test(NAME consumer_project_against_install
  COMMAND ${CMAKE_COMMAND}
    -DFLOWSLAM_BINARY_DIR=${PROJECT_BINARY_DIR}
    -DCONSUMER_SOURCE_DIR=${PROJECT_SOURCE_DIR}/examples/consumer
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
    -DCMAKE_GENERATOR=${CMAKE_GENERATOR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
set_tests_properties(consumer_project_against_install PROPERTIES TIMEOUT 900 LABELS "install")

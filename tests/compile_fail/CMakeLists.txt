# SPDX-License-Identifier: BSD-3-Clause
# Compile-fail tests: each source is built on demand by its ctest (an EXCLUDE_FROM_ALL object library, so the flags
# and include paths are flowslam::flowslam's) and the test passes only when the compiler's output holds the expected
# static_assert message; the same source built with FLOWSLAM_COMPILE_FAIL_CONTROL must compile (so the failure is
# the static_assert's, not a broken setup).
function(flowslam_add_compile_fail_test name source regex)
  add_library(${name} OBJECT EXCLUDE_FROM_ALL ${source})
  target_link_libraries(${name} PRIVATE flowslam::flowslam)
  add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${name})
  set_tests_properties(${name} PROPERTIES PASS_REGULAR_EXPRESSION "${regex}")

  add_library(${name}_control OBJECT EXCLUDE_FROM_ALL ${source})
  target_link_libraries(${name}_control PRIVATE flowslam::flowslam)
  target_compile_definitions(${name}_control PRIVATE FLOWSLAM_COMPILE_FAIL_CONTROL)
  add_test(NAME ${name}_control COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${name}_control)
endfunction()

flowslam_add_compile_fail_test(compile_fail_learned_weighting_needs_learned_association
  learned_weighting_needs_learned_association.cpp
  "learned confidence weighting needs a learned association")

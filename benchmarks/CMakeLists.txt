# SPDX-License-Identifier: BSD-3-Clause
find_package(benchmark REQUIRED)

# flowslam_add_benchmark(NAME SOURCES... [LIBS ...])
function(flowslam_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE benchmark::benchmark flowslam_warnings ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE FLOWSLAM_DEFAULT_DATA_DIR="${FLOWSLAM_DEFAULT_DATA_DIR}")
  if(FLOWSLAM_NATIVE_ARCH)
    target_compile_options(${name} PRIVATE -march=native)
  endif()
endfunction()

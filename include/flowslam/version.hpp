// SPDX-License-Identifier: BSD-3-Clause
// flowslam: version and namespace macros.
#pragma once

// Kept as a plain header (not generated) so that the library compiles straight from the source tree
// with `-I include`; CMakeLists.txt reads the version from here.
#define FLOWSLAM_VERSION_MAJOR 0
#define FLOWSLAM_VERSION_MINOR 1
#define FLOWSLAM_VERSION_PATCH 0
#define FLOWSLAM_VERSION_STRING "0.1.0"

// Every public name lives in flowslam::v0_1 (an inline namespace), so two versions linked into one
// binary stay link-distinct.
#define FLOWSLAM_BEGIN_NAMESPACE \
  namespace flowslam {           \
  inline namespace v0_1 {
#define FLOWSLAM_END_NAMESPACE \
  }                            \
  }

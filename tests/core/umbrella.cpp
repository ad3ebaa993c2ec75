// SPDX-License-Identifier: BSD-3-Clause
// Compiled (syntax only) by the umbrella_header_compiles_from_source_tree test.
#include <flowslam/flowslam.hpp>

int main() { return flowslam::SE3d().translation().norm() == 0.0 ? 0 : 1; }

// SPDX-License-Identifier: BSD-3-Clause
#include <string>

#include <catch2/catch.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/version.hpp"

TEST_CASE("version macros are consistent", "[core]") {
  const std::string v = std::to_string(FLOWSLAM_VERSION_MAJOR) + "." + std::to_string(FLOWSLAM_VERSION_MINOR) +
                        "." + std::to_string(FLOWSLAM_VERSION_PATCH);
  REQUIRE(v == FLOWSLAM_VERSION_STRING);
}

TEST_CASE("ParseError names the file and the line", "[core]") {
  const flowslam::ParseError e("poses.txt", 17, "expected 8 numbers, got 7");
  REQUIRE(std::string(e.what()) == "poses.txt:17: expected 8 numbers, got 7");
  REQUIRE(e.line() == 17);
  REQUIRE(e.file() == "poses.txt");
  REQUIRE_THROWS_AS(throw e, flowslam::Error);
}

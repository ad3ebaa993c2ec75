// SPDX-License-Identifier: BSD-3-Clause
// Tests of io/detail/parse.hpp: exact timestamps, strict numbers, field splitting, line reading, quaternions.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "fixtures.hpp"
#include "flowslam/io/detail/parse.hpp"

using flowslam::detail::parse_finite_double;
using flowslam::detail::parse_int64;
using flowslam::detail::parse_timestamp_ns;
using flowslam::detail::split_fields;
using flowslam::detail::trim;
using Catch::Matchers::Contains;

namespace {
std::vector<std::string> fields(std::string_view line, std::string_view seps = " \t,") {
  std::vector<std::string> out;
  for (const auto f : split_fields(line, seps)) out.emplace_back(f);
  return out;
}
}  // namespace

TEST_CASE("trim drops ASCII white space at both ends only", "[io][parse]") {
  CHECK(trim("  a b \t\r\n") == "a b");
  CHECK(trim("") == "");
  CHECK(trim(" \t ") == "");
  CHECK(trim("x") == "x");
}

TEST_CASE("split_fields: white space collapses, commas delimit exactly one field", "[io][parse]") {
  using V = std::vector<std::string>;
  CHECK(fields("1 2   3") == V{"1", "2", "3"});
  CHECK(fields("  1\t2  ") == V{"1", "2"});
  CHECK(fields("1, 2 ,3") == V{"1", "2", "3"});
  CHECK(fields("1,,3") == V{"1", "", "3"});
  CHECK(fields("a,b,") == V{"a", "b", ""});
  CHECK(fields(",a") == V{"", "a"});
  CHECK(fields("") == V{});
  CHECK(fields("   ") == V{});
  CHECK(fields("x y\r") == V{"x", "y"});
  // Only the separators asked for split: a comma stays inside a white-space-split field.
  CHECK(fields("1,5 2", " \t") == V{"1,5", "2"});
  CHECK(fields("a b,c", ",") == V{"a b", "c"});
}

TEST_CASE("parse_finite_double accepts plain decimal text", "[io][parse]") {
  CHECK(parse_finite_double("1.5") == 1.5);
  CHECK(parse_finite_double("-2e-3") == -2e-3);
  CHECK(parse_finite_double("+4") == 4.0);
  CHECK(parse_finite_double(".5") == 0.5);
  CHECK(parse_finite_double("3.") == 3.0);
  CHECK(parse_finite_double("1.76187114e-05") == 1.76187114e-05);
  CHECK(parse_finite_double("-1.284026908874511719e+01") == -1.284026908874511719e+01);
}

TEST_CASE("parse_finite_double rejects NaN, inf, garbage and partial numbers", "[io][parse]") {
  for (const char* bad : {"", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e400", "1.5x", "1.5 ",
                          " 1.5", "1,5", "+-1", "--1", "1e", "e5", ".", "-", "+", "0x1p3", "1..2", "1e5.5"}) {
    INFO("input '" << bad << "'");
    CHECK_FALSE(parse_finite_double(bad).has_value());
  }
}

TEST_CASE("parse_int64 is strict and range-checked", "[io][parse]") {
  CHECK(parse_int64("1403636579763555584") == 1403636579763555584LL);
  CHECK(parse_int64("-7") == -7);
  CHECK(parse_int64("+3") == 3);
  CHECK(parse_int64("9223372036854775807") == std::numeric_limits<std::int64_t>::max());
  for (const char* bad : {"", "9223372036854775808", "1.0", "1e3", "12a", " 1", "+-1", "-", "0x10"}) {
    INFO("input '" << bad << "'");
    CHECK_FALSE(parse_int64(bad).has_value());
  }
}

TEST_CASE("parse_timestamp_ns is exact where a double is not", "[io][parse]") {
  // TUM RGB-D stamps: 6 decimals.
  CHECK(parse_timestamp_ns("1305031102.175304") == 1305031102175304000LL);
  // numpy %.18e (EuRoC seconds written by evaluation tools): all 19 significant digits survive.
  CHECK(parse_timestamp_ns("1.403638128940097094e+09") == 1403638128940097094LL);
  CHECK(parse_timestamp_ns("1.403638128940097094E+09") == 1403638128940097094LL);
  // The double route loses the last digits: this is why the parser works on the decimal string.
  const double via_double = 1.403638128940097094e+09 * 1e9;
  CHECK(static_cast<std::int64_t>(via_double) != 1403638128940097094LL);
  // KITTI times.txt.
  CHECK(parse_timestamp_ns("0.000000e+00") == 0);
  CHECK(parse_timestamp_ns("1.036224e-01") == 103622400);
  CHECK(parse_timestamp_ns("4.540000e+02") == 454000000000LL);
  // Plain forms.
  CHECK(parse_timestamp_ns("12") == 12000000000LL);
  CHECK(parse_timestamp_ns("+12") == 12000000000LL);
  CHECK(parse_timestamp_ns(".25") == 250000000);
  CHECK(parse_timestamp_ns("3.") == 3000000000LL);
  CHECK(parse_timestamp_ns("-0.5") == -500000000);
  CHECK(parse_timestamp_ns("0") == 0);
  CHECK(parse_timestamp_ns("-0e5") == 0);
  CHECK(parse_timestamp_ns("0000001.000000001") == 1000000001);
  CHECK(parse_timestamp_ns("1e-9") == 1);
  CHECK(parse_timestamp_ns("1.5e3") == 1500000000000LL);
  CHECK(parse_timestamp_ns("15000e-4") == 1500000000);
}

TEST_CASE("parse_timestamp_ns rounds below one nanosecond to nearest, ties away from zero", "[io][parse]") {
  CHECK(parse_timestamp_ns("1.0000000004") == 1000000000);
  CHECK(parse_timestamp_ns("1.0000000005") == 1000000001);
  CHECK(parse_timestamp_ns("1.00000000049999") == 1000000000);
  CHECK(parse_timestamp_ns("-1.0000000005") == -1000000001);
  CHECK(parse_timestamp_ns("0.00000000049") == 0);
  CHECK(parse_timestamp_ns("5e-10") == 1);
  CHECK(parse_timestamp_ns("4e-11") == 0);
  CHECK(parse_timestamp_ns("1.234567890123456789e+01") == 12345678901LL);
  CHECK(parse_timestamp_ns("9.999999999999e-1") == 1000000000);
}

TEST_CASE("parse_timestamp_ns rejects malformed and out-of-range text", "[io][parse]") {
  for (const char* bad : {"", " 1", "1 ", "1.2.3", "1e", "1e+", "e5", ".", "-", "nan", "inf", "1,5", "0x10", "1s",
                          "--1", "1e5e5", "9.3e9", "-9.3e9", "1e30", "1e99999999999"}) {
    INFO("input '" << bad << "'");
    CHECK_FALSE(parse_timestamp_ns(bad).has_value());
  }
  // The int64 range edge: 9223372036.854775807 s is the largest, one more nanosecond overflows.
  CHECK(parse_timestamp_ns("9223372036.854775807") == std::numeric_limits<std::int64_t>::max());
  CHECK_FALSE(parse_timestamp_ns("9223372036.854775808").has_value());
  CHECK(parse_timestamp_ns("-9223372036.854775807") == -std::numeric_limits<std::int64_t>::max());
}

TEST_CASE("read_data_lines skips comments and blanks and keeps 1-based line numbers", "[io][parse]") {
  flowslam::testing::TempDir dir;
  const auto file = dir / "a.txt";
  flowslam::testing::write_text(file, "# header\r\n\r\n1 2\r\n   # indented comment\n  3 4  \n");
  const auto lines = flowslam::detail::read_data_lines(file);
  REQUIRE(lines.size() == 2);
  CHECK(lines[0].number == 3);
  CHECK(lines[0].text == "1 2");
  CHECK(lines[1].number == 5);
  CHECK(lines[1].text == "3 4");
  CHECK_THAT(flowslam::testing::error_of([&] { (void)flowslam::detail::read_data_lines(dir / "missing.txt"); }),
             Contains("missing.txt"));
}

TEST_CASE("expect_* helpers throw ParseError naming file, line and the field", "[io][parse]") {
  using flowslam::ParseError;
  try {
    (void)flowslam::detail::expect_finite_double("nan", "poses.txt", 17, "tx");
    FAIL("no throw");
  } catch (const ParseError& e) {
    CHECK(e.file() == "poses.txt");
    CHECK(e.line() == 17);
    CHECK_THAT(std::string(e.what()), Contains("poses.txt:17:") && Contains("tx") && Contains("nan"));
  }
  CHECK_THROWS_AS(flowslam::detail::expect_timestamp_ns("12x", "f", 1), ParseError);
  CHECK_THROWS_AS(flowslam::detail::expect_int64("1.5", "f", 1, "id"), ParseError);
  CHECK(flowslam::detail::expect_timestamp_ns("1.5", "f", 1) == 1500000000);
}

TEST_CASE("checked_unit_quaternion renormalises within 1e-3 and rejects beyond", "[io][parse]") {
  using flowslam::detail::checked_unit_quaternion;
  const double s = 1.0 + 5e-4;  // |q| = 1.0005: accepted and normalised
  const auto q = checked_unit_quaternion(s * 0.5, s * 0.5, s * 0.5, s * 0.5, "gt.txt", 3);
  CHECK(q.norm() == Approx(1.0).margin(1e-15));
  CHECK(q.w() == Approx(0.5).margin(1e-15));
  CHECK_THAT(flowslam::testing::error_of([] { (void)checked_unit_quaternion(0.0, 0.0, 0.0, 0.0, "gt.txt", 9); }),
             Contains("gt.txt:9:") && Contains("not unit"));
  CHECK_THAT(flowslam::testing::error_of([] { (void)checked_unit_quaternion(1.002, 0.0, 0.0, 0.0, "gt.txt", 4); }),
             Contains("gt.txt:4:"));
  CHECK_THAT(flowslam::testing::error_of([] { (void)checked_unit_quaternion(0.998, 0.0, 0.0, 0.0, "gt.txt", 5); }),
             Contains("gt.txt:5:"));
}

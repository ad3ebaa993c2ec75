// SPDX-License-Identifier: BSD-3-Clause
// FlowField: storage layout and bilinear sampling (flow_at / confidence_at) against hand-computed values.
#include <catch2/catch.hpp>

#include "flowslam/flow/flow_field.hpp"

using namespace flowslam;

TEST_CASE("FlowField samples flow and confidence bilinearly", "[flow][field]") {
  FlowField f;
  f.resize(4, 3);
  REQUIRE(f.flow.size() == 24);
  REQUIRE(f.confidence.size() == 24);
  // flow_x = x + 10·y, flow_y = −2x + y (affine, so bilinear sampling is exact); confidence_x = 0.1·x, y = 0.2·y.
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 4; ++x) {
      const std::size_t i = static_cast<std::size_t>(y * 4 + x);
      f.flow[i] = static_cast<float>(x + 10 * y);
      f.flow[12 + i] = static_cast<float>(-2 * x + y);
      f.confidence[i] = 0.1f * static_cast<float>(x);
      f.confidence[12 + i] = 0.2f * static_cast<float>(y);
    }
  CHECK(f.flow_at(2, 1).x() == 12.0f);
  CHECK(f.flow_at(2, 1).y() == -3.0f);
  const Vec2f p(1.25f, 0.5f);
  CHECK(f.flow_at(p).x() == Approx(1.25 + 5.0));
  CHECK(f.flow_at(p).y() == Approx(-2.5 + 0.5));
  CHECK(f.confidence_at(p).x() == Approx(0.125));
  CHECK(f.confidence_at(p).y() == Approx(0.1));
  // the last column and row are reachable exactly; outside is clamped to the border
  CHECK(f.flow_at(Vec2f(3.0f, 2.0f)).x() == Approx(23.0));
  CHECK(f.flow_at(Vec2f(7.0f, -4.0f)).x() == Approx(3.0));
  CHECK(f.flow_at(Vec2f(2.5f, 1.75f)).y() == Approx(-5.0 + 1.75));
  // a non-affine field: a single bump at (1, 1)
  FlowField g;
  g.resize(3, 3);
  std::fill(g.flow.begin(), g.flow.end(), 0.0f);
  g.flow[4] = 8.0f;
  CHECK(g.flow_at(Vec2f(1.5f, 1.25f)).x() == Approx(8.0 * 0.5 * 0.75));
  CHECK(g.flow_at(Vec2f(0.5f, 0.5f)).x() == Approx(2.0));
  FlowField empty;
  CHECK_THROWS_AS(empty.flow_at(Vec2f(0.0f, 0.0f)), Error);
}

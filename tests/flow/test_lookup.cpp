// SPDX-License-Identifier: BSD-3-Clause
// The pixel-centre correlation lookup of flowgru.py (q = (c + ½)/2^ℓ − ½, zero taps outside) against a hand computation.
#include <catch2/catch.hpp>

#include "flowslam/nn/correlation.hpp"

using namespace flowslam;

namespace {
/// One source cell with feature 1 and a 4×4 target map f2(y, x) = 1 + x + 4y, so level 0 = f2 and level 1 is the
/// 2×2 mean: [[3.5, 5.5], [11.5, 13.5]].
CorrPyramid<float> tiny_pyramid() {
  Tensor3<float> f1(1, 1, 1);
  f1(0, 0, 0) = 1.0f;
  Tensor3<float> f2(1, 4, 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) f2(0, y, x) = static_cast<float>(1 + x + 4 * y);
  Workspace<float> ws;
  CorrPyramid<float> p;
  p.build(cview(f1), cview(f2), 2, 1.0, ws);
  return p;
}
Tensor3<float> at(float x, float y) {
  Tensor3<float> c(2, 1, 1);
  c(0, 0, 0) = x;
  c(1, 0, 0) = y;
  return c;
}
}  // namespace

TEST_CASE("pixel-centre lookup matches a hand computation", "[flow][lookup]") {
  const CorrPyramid<float> p = tiny_pyramid();
  REQUIRE(p.level(1)(0, 0, 0) == 3.5f);
  REQUIRE(p.level(1)(0, 1, 1) == 13.5f);
  Tensor3<float> out;
  SECTION("radius 0, inside") {
    // level 0 at (1, 0.5): 1 + 1 + 4·0.5 = 4. level 1 at ((1.5)/2 − ½, (1)/2 − ½) = (0.25, 0):
    // 0.75·3.5 + 0.25·5.5 = 4.0.
    p.lookup(cview(at(1.0f, 0.5f)), 0, out, nullptr, CorrLookupAlignment::kPixelCentre);
    REQUIRE(out.dimension(0) == 2);
    CHECK(out(0, 0, 0) == Approx(4.0));
    CHECK(out(1, 0, 0) == Approx(4.0));
    // RAFT's convention queries level 1 at (0.5, 0.25): 0.75·(0.5·3.5 + 0.5·5.5) + 0.25·(0.5·11.5 + 0.5·13.5) = 6.5.
    p.lookup(cview(at(1.0f, 0.5f)), 0, out);
    CHECK(out(1, 0, 0) == Approx(6.5));
  }
  SECTION("taps outside the grid contribute zero") {
    // level 0 at (−0.5, 0): half of the tap at x = −1 (0) + half of f2(0, 0) = 0.5.
    // level 1 at ((0)/2 − ½, (0.5)/2 − ½) = (−0.5, −0.25): only tap (0, 0) inside, weight 0.5·0.75 → 1.3125.
    p.lookup(cview(at(-0.5f, 0.0f)), 0, out, nullptr, CorrLookupAlignment::kPixelCentre);
    CHECK(out(0, 0, 0) == Approx(0.5));
    CHECK(out(1, 0, 0) == Approx(3.5 * 0.375));
  }
  SECTION("radius 1: x-offset-major channel order within each level") {
    // channel l·9 + (dx+1)·3 + (dy+1); level 0 at (1 + dx, 1 + dy) = 1 + (1+dx) + 4(1+dy).
    p.lookup(cview(at(1.0f, 1.0f)), 1, out, nullptr, CorrLookupAlignment::kPixelCentre);
    REQUIRE(out.dimension(0) == 18);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        CHECK(out((dx + 1) * 3 + (dy + 1), 0, 0) == Approx(1 + (1 + dx) + 4 * (1 + dy)));
    // level 1 at (0.25, 0.25) + (dx, dy); dx = +1, dy = 0 → (1.25, 0.25): taps x = 1 (0.75) and x = 2 (outside),
    // rows 0 (0.75) and 1 (0.25): 0.75·(0.75·5.5) + 0.25·(0.75·13.5) = 5.625.
    CHECK(out(9 + 2 * 3 + 1, 0, 0) == Approx(0.75 * 0.75 * 5.5 + 0.25 * 0.75 * 13.5));
  }
}

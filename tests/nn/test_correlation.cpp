// SPDX-License-Identifier: BSD-3-Clause
// nn/ correlation pyramid: the volume, the pooled levels and the radius lookup against brute force.
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include <catch2/catch.hpp>

#include "flowslam/nn/correlation.hpp"
#include "reference.hpp"

using namespace flowslam;
using namespace flowslam::nn_test;

namespace {

/// Brute-force level ℓ: the (H1·W1, H2, W2) volume scale·⟨f1[:, p], f2[:, y, x]⟩ pooled 2×2 ℓ times.
template <class S>
Map3 brute_level(const Tensor3<S>& f1, const Tensor3<S>& f2, double scale, int level) {
  const Index d = f1.dimension(0), n1 = f1.dimension(1) * f1.dimension(2);
  Map3 c(n1, f2.dimension(1), f2.dimension(2));
  for (Index p = 0; p < n1; ++p)
    for (Index y = 0; y < c.h; ++y)
      for (Index x = 0; x < c.w; ++x) {
        double acc = 0;
        for (Index k = 0; k < d; ++k)
          acc += static_cast<double>(f1.data()[k * n1 + p]) * static_cast<double>(f2(k, y, x));
        c(p, y, x) = scale * acc;
      }
  for (int l = 0; l < level; ++l) {
    Map3 nxt(c.c, c.h / 2, c.w / 2);
    for (Index p = 0; p < c.c; ++p)
      for (Index y = 0; y < nxt.h; ++y)
        for (Index x = 0; x < nxt.w; ++x)
          nxt(p, y, x) = 0.25 * (c(p, 2 * y, 2 * x) + c(p, 2 * y, 2 * x + 1) + c(p, 2 * y + 1, 2 * x) +
                                 c(p, 2 * y + 1, 2 * x + 1));
    c = nxt;
  }
  return c;
}

}  // namespace

TEMPLATE_TEST_CASE("CorrPyramid levels equal the brute-force pooled volume", "[nn][corr]", float, double) {
  using S = TestType;
  std::mt19937 rng(31);
  const Index d = 16;
  Tensor3<S> f1(d, 5, 6), f2(d, 9, 13);  // odd target sizes: floor pooling 9×13 → 4×6 → 2×3
  fill_uniform(f1, rng);
  fill_uniform(f2, rng);
  ThreadPool pool(2);
  Workspace<S> ws(&pool);
  CorrPyramid<S> corr;
  corr.build(cview(f1), cview(f2), 3, CorrPyramid<S>::raft_scale(d), ws);
  REQUIRE(corr.num_levels() == 3);
  for (int l = 0; l < 3; ++l) {
    INFO("level " << l);
    const Map3 ref = brute_level(f1, f2, 1.0 / std::sqrt(16.0), l);
    REQUIRE(corr.level(l).dimension(0) == 30);
    REQUIRE(corr.level(l).dimension(1) == ref.h);
    REQUIRE(corr.level(l).dimension(2) == ref.w);
    CHECK(max_abs_diff(corr.level(l), ref) < (std::is_same_v<S, float> ? 1e-5 : 1e-13));
  }
  CHECK_THROWS_WITH(corr.build(cview(f1), cview(f2), 5, 1.0, ws), Catch::Contains("cannot be pooled 4 times"));
  Tensor3<S> f3(d + 1, 2, 2);
  CHECK_THROWS_WITH(corr.build(cview(f1), cview(f3), 1, 1.0, ws), Catch::Contains("feature dimensions differ"));
}

namespace {
/// Random features f1 (d, h1, w1), f2 (d, h2, w2) and their pyramid at DROID's scale.
template <class S>
struct RandomPyramid {
  Tensor3<S> f1, f2;
  CorrPyramid<S> corr;
  RandomPyramid(std::mt19937& rng, Index d, Index h1, Index w1, Index h2, Index w2, int levels)
      : f1(d, h1, w1), f2(d, h2, w2) {
    fill_uniform(f1, rng);
    fill_uniform(f2, rng);
    Workspace<S> ws;
    corr.build(cview(f1), cview(f2), levels, CorrPyramid<S>::kDroidScale, ws);
  }
};
}  // namespace

TEMPLATE_TEST_CASE("CorrPyramid::lookup equals brute-force bilinear window sampling", "[nn][corr]", float, double) {
  using S = TestType;
  std::mt19937 rng(37);
  const Index d = 8, h1 = 6, w1 = 7, h2 = 12, w2 = 16;
  const int levels = 3;
  const int r = GENERATE(2, 8);  // 8: beyond the separable patch path (radius ≤ 7), the plain gather
  const RandomPyramid<S> pair(rng, d, h1, w1, h2, w2, levels);
  const Tensor3<S>& f1 = pair.f1;
  const Tensor3<S>& f2 = pair.f2;
  const CorrPyramid<S>& corr = pair.corr;
  // Matches anywhere, including far outside the target grid, on exact integers and with NaN.
  Tensor3<S> coords(2, h1, w1);
  std::uniform_real_distribution<double> ux(-6.0, w2 + 6.0), uy(-6.0, h2 + 6.0);
  for (Index p = 0; p < h1 * w1; ++p) {
    coords.data()[p] = static_cast<S>(ux(rng));
    coords.data()[h1 * w1 + p] = static_cast<S>(uy(rng));
  }
  coords(0, 0, 0) = S(3);
  coords(1, 0, 0) = S(4);  // integer: samples are exact volume entries
  coords(0, 0, 1) = S(-1e30);
  coords(0, 0, 2) = std::numeric_limits<S>::quiet_NaN();
  coords(1, 0, 3) = S(1e30);
  Tensor3<S> out;
  ThreadPool pool(2);
  corr.lookup(cview(coords), r, out, &pool);
  const Index side = 2 * r + 1;
  REQUIRE(out.dimension(0) == levels * side * side);
  REQUIRE(corr.lookup_channels(r) == levels * side * side);
  double worst = 0;
  for (int l = 0; l < levels; ++l) {
    const Map3 lv = brute_level(f1, f2, 1.0 / 16.0, l);
    for (Index p = 0; p < h1 * w1; ++p) {
      const double x = static_cast<double>(coords.data()[p]) / std::pow(2.0, l);
      const double y = static_cast<double>(coords.data()[h1 * w1 + p]) / std::pow(2.0, l);
      for (Index i = 0; i < side; ++i)
        for (Index j = 0; j < side; ++j) {
          const double ref = std::isfinite(x) && std::abs(x) < 1e6 && std::abs(y) < 1e6
                                 ? bilinear_zero(lv, p, x + static_cast<double>(i - r), y + static_cast<double>(j - r))
                                 : 0.0;
          const double got = static_cast<double>(out.data()[((l * side + i) * side + j) * h1 * w1 + p]);
          worst = std::max(worst, std::abs(got - ref));
        }
    }
  }
  CHECK(worst < (std::is_same_v<S, float> ? 1e-5 : 1e-13));
  Tensor3<S> wrong(2, h1 + 1, w1);
  CHECK_THROWS_WITH(corr.lookup(cview(wrong), r, out), Catch::Contains("must be (2, 6, 7)"));
}

TEMPLATE_TEST_CASE("CorrPyramid::lookup_rows holds lookup's samples per pixel, dy-major", "[nn][corr]", float, double) {
  using S = TestType;
  std::mt19937 rng(53);
  const Index d = 8, h1 = 9, w1 = 31, h2 = 12, w2 = 16;  // 279 source pixels: two tasks of the pool
  const int levels = 3;
  // 1–4: the compile-time-radius kernel; 5: the run-time patch kernel; 8: the plain gather.
  const int r = GENERATE(1, 3, 4, 5, 8);
  const auto alignment = GENERATE(CorrLookupAlignment::kRaft, CorrLookupAlignment::kPixelCentre);
  const RandomPyramid<S> pair(rng, d, h1, w1, h2, w2, levels);
  const CorrPyramid<S>& corr = pair.corr;
  const Index n1 = h1 * w1;
  Tensor3<S> coords(2, h1, w1);
  std::uniform_real_distribution<double> ux(-6.0, w2 + 6.0), uy(-6.0, h2 + 6.0);
  for (Index p = 0; p < n1; ++p) {
    coords.data()[p] = static_cast<S>(ux(rng));
    coords.data()[n1 + p] = static_cast<S>(uy(rng));
  }
  coords.data()[5] = S(7);  // a window wholly inside the map at every level
  coords.data()[n1 + 5] = S(6);
  coords.data()[1] = S(-1e30);
  coords.data()[2] = std::numeric_limits<S>::quiet_NaN();
  Tensor3<S> planes;
  Tensor2<S> rows;
  ThreadPool pool(2);
  corr.lookup(cview(coords), r, planes, nullptr, alignment);
  corr.lookup_rows(cview(coords), r, rows, &pool, alignment);
  const Index side = 2 * r + 1;
  const Index channels = levels * side * side;
  REQUIRE(rows.dimension(0) == n1);
  REQUIRE(rows.dimension(1) == channels);
  double worst = 0;
  for (Index p = 0; p < n1; ++p)
    for (Index l = 0; l < levels; ++l)
      for (Index i = 0; i < side; ++i)    // dx + r
        for (Index j = 0; j < side; ++j)  // dy + r
          worst = std::max(worst, std::abs(static_cast<double>(rows(p, (l * side + j) * side + i)) -
                                           static_cast<double>(planes((l * side + i) * side + j, p / w1, p % w1))));
  CHECK(worst < (std::is_same_v<S, float> ? 1e-6 : 1e-14));
  Tensor3<S> wrong(2, h1, w1 + 1);
  CHECK_THROWS_WITH(corr.lookup_rows(cview(wrong), r, rows), Catch::Contains("must be (2, 9, 31)"));
}

TEST_CASE("CorrPyramid::lookup channels are x-offset-major and coords are (x, y) pixel centres", "[nn][corr]") {
  // One-hot features: target pixel t has feature e_t, so C⁰[p, ·] peaks only at the pixel f1[:, p] points to.
  const Index h2 = 5, w2 = 6, d = h2 * w2;
  Tensor3<double> f2(d, h2, w2), f1(d, 1, 1);
  f2.setZero();
  for (Index t = 0; t < d; ++t) f2(t, t / w2, t % w2) = 1.0;
  const Index ty = 2, tx = 4;  // the match of the single source pixel
  f1.setZero();
  f1(ty * w2 + tx, 0, 0) = 1.0;
  Workspace<double> ws;
  CorrPyramid<double> corr;
  corr.build(cview(f1), cview(f2), 1, 1.0, ws);
  Tensor3<double> coords(2, 1, 1), out;
  coords(0, 0, 0) = static_cast<double>(tx - 1);  // x one column left of the match
  coords(1, 0, 0) = static_cast<double>(ty);      // y on it
  const int r = 1;
  corr.lookup(cview(coords), r, out);
  // The peak is at dx = +1, dy = 0: channel (dx + r)·3 + (dy + r) = 7.
  for (Index ch = 0; ch < 9; ++ch) CHECK(out(ch, 0, 0) == (ch == 7 ? 1.0 : 0.0));
  // Half a pixel left of the match: the offsets dx = 0 and dx = +1 sample at tx ∓ 0.5 and each get half the peak.
  coords(0, 0, 0) = static_cast<double>(tx) - 0.5;
  corr.lookup(cview(coords), r, out);
  for (Index ch = 0; ch < 9; ++ch) CHECK(out(ch, 0, 0) == Approx(ch == 4 || ch == 7 ? 0.5 : 0.0).margin(1e-15));
}

TEST_CASE("CorrPyramid build and lookup are bit-identical for any thread count", "[nn][corr][threads]") {
  std::mt19937 rng(43);
  Tensor3<float> f1(32, 30, 40), f2(32, 30, 40), coords(2, 30, 40);
  fill_uniform(f1, rng);
  fill_uniform(f2, rng);
  fill_uniform(coords, rng, -3.0, 43.0);
  Workspace<float> ws1;
  CorrPyramid<float> ref;
  ref.build(cview(f1), cview(f2), 3, CorrPyramid<float>::kDroidScale, ws1);
  Tensor3<float> ref_out;
  ref.lookup(cview(coords), 3, ref_out);
  ThreadPool pool(2);
  Workspace<float> ws2(&pool);
  CorrPyramid<float> par;
  par.build(cview(f1), cview(f2), 3, CorrPyramid<float>::kDroidScale, ws2);
  Tensor3<float> out;
  par.lookup(cview(coords), 3, out, &pool);
  for (int l = 0; l < 3; ++l)
    CHECK(std::memcmp(ref.level(l).data(), par.level(l).data(), sizeof(float) * static_cast<std::size_t>(ref.level(l).size())) == 0);
  CHECK(std::memcmp(ref_out.data(), out.data(), sizeof(float) * static_cast<std::size_t>(out.size())) == 0);
}

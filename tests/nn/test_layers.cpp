// SPDX-License-Identifier: BSD-3-Clause
// nn/ layers: activations, instance norm, average pooling, bilinear and convex upsampling, residual blocks.
#include <cmath>
#include <limits>
#include <random>

#include <catch2/catch.hpp>

#include "flowslam/nn/layers/activations.hpp"
#include "flowslam/nn/layers/norm.hpp"
#include "flowslam/nn/layers/pooling.hpp"
#include "flowslam/nn/layers/residual_block.hpp"
#include "flowslam/nn/layers/upsample.hpp"
#include "reference.hpp"

using namespace flowslam;
using namespace flowslam::nn_test;

TEMPLATE_TEST_CASE("activations match their definitions", "[nn][activation]", float, double) {
  using S = TestType;
  Tensor3<S> t(1, 1, 201);
  for (Index i = 0; i < 201; ++i) t(0, 0, i) = static_cast<S>(-50.0 + 0.5 * static_cast<double>(i));
  const Map3 x = to_map(t);
  // Eigen's vectorised float tanh/logistic are rational approximations within a few ulp.
  const double tol = std::is_same_v<S, float> ? 5e-7 : 1e-15;
  Tensor3<S> r = t, th = t, sg = t;
  relu_inplace(r);
  tanh_inplace(th);
  sigmoid_inplace(sg);
  for (Index i = 0; i < 201; ++i) {
    const double v = x.v[static_cast<std::size_t>(i)];
    CHECK(static_cast<double>(r(0, 0, i)) == std::max(v, 0.0));
    CHECK(std::abs(static_cast<double>(th(0, 0, i)) - std::tanh(v)) < tol);
    CHECK(std::abs(static_cast<double>(sg(0, 0, i)) - sigmoid(v)) < tol);
  }
}

TEMPLATE_TEST_CASE("instance norm matches the naive definition", "[nn][norm]", float, double) {
  using S = TestType;
  std::mt19937 rng(3);
  for (const auto& [c, h, w] : {std::array<Index, 3>{3, 5, 7}, std::array<Index, 3>{4, 64, 80}}) {
    Tensor3<S> t(c, h, w);
    fill_uniform(t, rng, -3.0, 5.0);  // a non-zero mean
    Map3 ref = to_map(t);
    instance_norm_naive(ref);
    Tensor3<S> a = t;
    instance_norm_inplace(a);
    CHECK(max_abs_diff(a, ref) < (std::is_same_v<S, float> ? 2e-6 : 1e-12));
    // fused ReLU, and a thread pool (one task per channel)
    ThreadPool pool(2);
    Tensor3<S> b = t;
    instance_norm_inplace(b, Activation::kRelu, kInstanceNormEps, &pool);
    relu_naive(ref);
    CHECK(max_abs_diff(b, ref) < (std::is_same_v<S, float> ? 2e-6 : 1e-12));
  }
  // A constant channel normalises to 0 (ε keeps it finite).
  Tensor3<S> k(1, 4, 4);
  k.setConstant(S(3));
  instance_norm_inplace(k);
  for (Index i = 0; i < k.size(); ++i) CHECK(k.data()[i] == S(0));
}

TEMPLATE_TEST_CASE("avg_pool2d matches the naive window mean", "[nn][pool]", float, double) {
  using S = TestType;
  std::mt19937 rng(4);
  for (const auto& [k, s, h, w] : {std::array<int, 4>{2, 2, 7, 9}, std::array<int, 4>{3, 2, 8, 7},
                                   std::array<int, 4>{2, 1, 4, 5}, std::array<int, 4>{1, 1, 3, 3}}) {
    Tensor3<S> t(3, h, w);
    fill_uniform(t, rng);
    Tensor3<S> out;
    avg_pool2d(cview(t), k, s, out);
    const Map3 in = to_map(t);
    const Index ho = (h - k) / s + 1, wo = (w - k) / s + 1;
    REQUIRE(out.dimension(1) == ho);
    REQUIRE(out.dimension(2) == wo);
    Map3 ref(3, ho, wo);
    for (Index c = 0; c < 3; ++c)
      for (Index y = 0; y < ho; ++y)
        for (Index x = 0; x < wo; ++x) {
          double sum = 0;
          for (int i = 0; i < k; ++i)
            for (int j = 0; j < k; ++j) sum += in(c, y * s + i, x * s + j);
          ref(c, y, x) = sum / (k * k);
        }
    CHECK(max_abs_diff(out, ref) < (std::is_same_v<S, float> ? 1e-6 : 1e-14));
  }
  Tensor3<S> small(1, 1, 3), out;
  small.setZero();
  CHECK_THROWS_WITH(avg_pool2d(cview(small), 2, 2, out), Catch::Contains("smaller than the 2×2 window"));
}

TEST_CASE("resize_bilinear reproduces PyTorch's interpolate on a 2x2 image", "[nn][upsample]") {
  Tensor3<double> t(1, 2, 2);
  t.setValues({{{1.0, 2.0}, {3.0, 4.0}}});
  Tensor3<double> out;
  // F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False)
  resize_bilinear(cview(t), 4, 4, false, out);
  const double half_pixel[4][4] = {
      {1.0, 1.25, 1.75, 2.0}, {1.5, 1.75, 2.25, 2.5}, {2.5, 2.75, 3.25, 3.5}, {3.0, 3.25, 3.75, 4.0}};
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) CHECK(out(0, y, x) == Approx(half_pixel[y][x]).margin(1e-12));
  // align_corners=True: the corners coincide, the rest is linear in between.
  resize_bilinear(cview(t), 4, 4, true, out);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) CHECK(out(0, y, x) == Approx(1.0 + 2.0 * y / 3.0 + x / 3.0).margin(1e-12));
}

TEMPLATE_TEST_CASE("resize_bilinear matches the naive formula and scales values", "[nn][upsample]", float, double) {
  using S = TestType;
  std::mt19937 rng(8);
  Tensor3<S> t(2, 5, 7);
  fill_uniform(t, rng);
  const Map3 in = to_map(t);
  for (const bool ac : {true, false}) {
    for (const auto& [oh, ow] : {std::array<Index, 2>{40, 56}, std::array<Index, 2>{3, 4}, std::array<Index, 2>{5, 7}}) {
      Tensor3<S> out;
      resize_bilinear(cview(t), oh, ow, ac, out, S(8));
      Map3 ref(2, oh, ow);
      for (Index c = 0; c < 2; ++c)
        for (Index y = 0; y < oh; ++y)
          for (Index x = 0; x < ow; ++x) {
            // source coordinate, then clamp-to-edge bilinear
            const auto src = [ac](Index d, Index n_in, Index n_out) {
              if (ac) return n_out > 1 ? static_cast<double>(d) * static_cast<double>(n_in - 1) / static_cast<double>(n_out - 1) : 0.0;
              return std::max(0.0, (static_cast<double>(d) + 0.5) * static_cast<double>(n_in) / static_cast<double>(n_out) - 0.5);
            };
            const double sy = std::min(src(y, 5, oh), 4.0), sx = std::min(src(x, 7, ow), 6.0);
            const auto y0 = static_cast<Index>(sy), x0 = static_cast<Index>(sx);
            const Index y1 = std::min<Index>(y0 + 1, 4), x1 = std::min<Index>(x0 + 1, 6);
            const double ay = sy - static_cast<double>(y0), ax = sx - static_cast<double>(x0);
            ref(c, y, x) = 8.0 * ((1 - ay) * ((1 - ax) * in(c, y0, x0) + ax * in(c, y0, x1)) +
                                  ay * ((1 - ax) * in(c, y1, x0) + ax * in(c, y1, x1)));
          }
      CHECK(max_abs_diff(out, ref) < (std::is_same_v<S, float> ? 1e-5 : 1e-12));
    }
  }
  // The same size with align_corners is the identity (times the value scale).
  Tensor3<S> same;
  resize_bilinear(cview(t), 5, 7, true, same);
  CHECK(max_abs_diff(same, in) < 1e-7);
}

TEMPLATE_TEST_CASE("convex_upsample matches RAFT's softmax-weighted 3x3 unfold", "[nn][upsample]", float, double) {
  using S = TestType;
  std::mt19937 rng(12);
  const Index c = 2, h = 4, w = 5;
  for (const int f : {2, 8}) {
    Tensor3<S> flow(c, h, w), mask(9 * f * f, h, w);
    fill_uniform(flow, rng, -3.0, 3.0);
    fill_uniform(mask, rng, -4.0, 4.0);
    Tensor3<S> out;
    convex_upsample(cview(flow), cview(mask), f, out, static_cast<S>(f));
    REQUIRE(out.dimension(1) == h * f);
    REQUIRE(out.dimension(2) == w * f);
    const Map3 fl = to_map(flow), m = to_map(mask);
    Map3 ref(c, h * f, w * f);
    for (Index y = 0; y < h; ++y)
      for (Index x = 0; x < w; ++x)
        for (Index i = 0; i < f; ++i)
          for (Index j = 0; j < f; ++j) {
            double e[9], z = 0;
            for (int k = 0; k < 9; ++k) z += (e[k] = std::exp(m(k * f * f + i * f + j, y, x)));
            for (Index ch = 0; ch < c; ++ch) {
              double acc = 0;
              for (int k = 0; k < 9; ++k) acc += e[k] / z * f * fl.at(ch, y + k / 3 - 1, x + k % 3 - 1);
              ref(ch, y * f + i, x * f + j) = acc;
            }
          }
    CHECK(max_abs_diff(out, ref) < (std::is_same_v<S, float> ? 1e-5 : 1e-12));
  }
  // A mask that selects the centre tap copies each coarse value (times f) into its f×f cell.
  const int f = 4;
  Tensor3<S> flow(1, 3, 3), mask(9 * f * f, 3, 3);
  fill_uniform(flow, rng);
  mask.setConstant(S(-100));
  for (Index k = 4 * f * f; k < 5 * f * f; ++k)
    for (Index y = 0; y < 3; ++y)
      for (Index x = 0; x < 3; ++x) mask(k, y, x) = S(100);
  Tensor3<S> out;
  convex_upsample(cview(flow), cview(mask), f, out, S(f));
  for (Index y = 0; y < 3 * f; ++y)
    for (Index x = 0; x < 3 * f; ++x) CHECK(out(0, y, x) == Approx(f * flow(0, y / f, x / f)).margin(1e-6));
  Tensor3<S> bad(9, 3, 3);
  CHECK_THROWS_WITH(convex_upsample(cview(flow), cview(bad), f, out, S(f)), Catch::Contains("9·f²"));
}

TEMPLATE_TEST_CASE("ResidualBlock matches conv / norm / ReLU composed naively", "[nn][residual]", float, double) {
  using S = TestType;
  std::mt19937 rng(21);
  for (const NormKind norm : {NormKind::kInstance, NormKind::kNone}) {
    for (const int stride : {1, 2}) {
      INFO("norm " << (norm == NormKind::kInstance ? "instance" : "none") << ", stride " << stride);
      const Index cin = stride == 1 ? 6 : 4, cout = 6, h = 9, w = 11;
      Tensor4<S> w1(cout, cin, 3, 3), w2(cout, cout, 3, 3), wd(cout, cin, 1, 1);
      Tensor1<S> b1(cout), b2(cout), bd(cout);
      for (auto* t : {&w1, &w2, &wd}) fill_uniform(*t, rng, -0.3, 0.3);
      for (auto* t : {&b1, &b2, &bd}) fill_uniform(*t, rng, -0.2, 0.2);
      std::optional<Conv2d<S>> down;
      if (stride != 1) down = Conv2d<S>(wd, bd, {.stride = stride});
      const ResidualBlock<S> block(Conv2d<S>(w1, b1, {.stride = stride, .padding = 1}), Conv2d<S>(w2, b2, {.padding = 1}),
                                   down, norm);
      Tensor3<S> in(cin, h, w);
      fill_uniform(in, rng, 0.0, 1.0);
      Workspace<S> ws;
      Tensor3<S> out;
      block.forward(cview(in), out, ws);

      const auto normalise = [norm](Map3& m) {
        if (norm == NormKind::kInstance) instance_norm_naive(m);
      };
      const Map3 x = to_map(in);
      Map3 y = conv2d_naive(x, w1, &b1, stride, 1, 1, 1);
      normalise(y);
      relu_naive(y);
      y = conv2d_naive(y, w2, &b2, 1, 1, 1, 1);
      normalise(y);
      relu_naive(y);
      Map3 sc = x;
      if (stride != 1) {
        sc = conv2d_naive(x, wd, &bd, stride, 0, 1, 1);
        normalise(sc);
      }
      for (std::size_t i = 0; i < y.v.size(); ++i) y.v[i] = std::max(0.0, y.v[i] + sc.v[i]);
      CHECK(max_abs_diff(out, y) < (std::is_same_v<S, float> ? 1e-5 : 1e-12));
    }
  }
}

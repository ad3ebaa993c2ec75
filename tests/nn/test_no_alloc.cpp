// SPDX-License-Identifier: BSD-3-Clause
// nn/ allocation discipline: after a warm-up call, the per-frame kernels make no heap allocation at all —
// counted at the C allocator itself, so Eigen's GEMM internals, std::thread machinery and operator new are covered.
//
// (tests/support/alloc_counter.hpp: glibc only, no sanitizers; elsewhere the test reports itself skipped.)
#include <cstddef>
#include <random>

#include <catch2/catch.hpp>

#include "flowslam/nn/basic_encoder.hpp"
#include "flowslam/nn/convgru.hpp"
#include "flowslam/nn/correlation.hpp"
#include "flowslam/nn/layers/upsample.hpp"
#include "reference.hpp"
#include "support/alloc_counter.hpp"

using namespace flowslam;
using namespace flowslam::nn_test;

using flowslam::testing::allocations_during;

TEST_CASE("the allocator counter sees allocations", "[nn][alloc]") {
#ifndef FLOWSLAM_TEST_COUNTS_MALLOC
  WARN("SKIPPED: allocation counting needs glibc without sanitizers");
  return;
#else
  std::vector<float>* v = nullptr;
  const long n = allocations_during([&] { v = new std::vector<float>(1000); });
  delete v;
  CHECK(n == 2);  // the vector object and its storage
#endif
}

TEST_CASE("a warmed-up ConvGRU loop, correlation lookup and upsampling allocate nothing", "[nn][alloc]") {
#ifndef FLOWSLAM_TEST_COUNTS_MALLOC
  WARN("SKIPPED: allocation counting needs glibc without sanitizers");
  return;
#else
  std::mt19937 rng(41);
  const Index hidden = 64, input = 96, h = 30, w = 40;  // a FlowGRU-sized update on a 40×30 grid
  const auto conv = [&] {
    Tensor4<float> wt(hidden, hidden + input, 3, 3);
    fill_uniform(wt, rng, -0.05, 0.05);
    Tensor1<float> b(hidden);
    fill_uniform(b, rng, -0.1, 0.1);
    return Conv2d<float>(wt, b, {.padding = 1});
  };
  const ConvGru<float> gru(conv(), conv(), conv());
  Tensor3<float> state(hidden, h, w), x(input, h, w), f1(32, h, w), f2(32, h, w), coords(2, h, w);
  for (auto* t : {&state, &x, &f1, &f2}) fill_uniform(*t, rng);
  for (Index y = 0; y < h; ++y)
    for (Index xx = 0; xx < w; ++xx) {
      coords(0, y, xx) = static_cast<float>(xx) + 0.3f;
      coords(1, y, xx) = static_cast<float>(y) - 0.7f;
    }
  for (const int threads : {1, 2}) {
    INFO(threads << " thread(s)");
    ThreadPool pool(threads);
    Workspace<float> ws(&pool);
    CorrPyramid<float> corr;
    Tensor3<float> window, up;
    const auto iteration = [&] {
      corr.lookup(cview(coords), 3, window, &pool);
      gru.step(state, cview(x), ws);
      resize_bilinear(cview(state), 8 * h, 8 * w, true, up, 8.0f, &pool);
    };
    corr.build(cview(f1), cview(f2), 3, CorrPyramid<float>::kDroidScale, ws);
    iteration();  // warm-up: buffers are sized here
    CHECK(allocations_during([&] {
            corr.build(cview(f1), cview(f2), 3, CorrPyramid<float>::kDroidScale, ws);  // a new pair, same size
            for (int it = 0; it < 5; ++it) iteration();
          }) == 0);
  }
#endif
}

TEST_CASE("a warmed-up DROID encoder forward allocates nothing", "[nn][alloc]") {
#ifndef FLOWSLAM_TEST_COUNTS_MALLOC
  WARN("SKIPPED: allocation counting needs glibc without sanitizers");
  return;
#else
  // Random weights in DROID's layout (the shapes are what matters here), on a 128×96 image.
  std::mt19937 rng(43);
  SafeTensorsWriter wr;
  const auto add_conv = [&](const std::string& name, Index o, Index i, Index k) {
    Tensor4<float> wt(o, i, k, k);
    fill_uniform(wt, rng, -0.1, 0.1);
    Tensor1<float> b(o);
    fill_uniform(b, rng, -0.1, 0.1);
    wr.add(name + ".weight", wt);
    wr.add(name + ".bias", b);
  };
  add_conv("conv1", 32, 3, 7);
  for (const char* l : {"layer1.0", "layer1.1"}) {
    add_conv(std::string(l) + ".conv1", 32, 32, 3);
    add_conv(std::string(l) + ".conv2", 32, 32, 3);
  }
  add_conv("layer2.0.conv1", 64, 32, 3);
  add_conv("layer2.0.conv2", 64, 64, 3);
  add_conv("layer2.0.downsample.0", 64, 32, 1);
  add_conv("layer2.1.conv1", 64, 64, 3);
  add_conv("layer2.1.conv2", 64, 64, 3);
  add_conv("layer3.0.conv1", 128, 64, 3);
  add_conv("layer3.0.conv2", 128, 128, 3);
  add_conv("layer3.0.downsample.0", 128, 64, 1);
  add_conv("layer3.1.conv1", 128, 128, 3);
  add_conv("layer3.1.conv2", 128, 128, 3);
  add_conv("conv2", 128, 128, 1);
  const SafeTensors file = SafeTensors::from_bytes(wr.bytes(), "random_droid.safetensors");
  Tensor3<float> image(3, 96, 128), out;
  fill_uniform(image, rng, -2.0, 2.0);
  for (const NormKind norm : {NormKind::kInstance, NormKind::kNone}) {
    auto enc = BasicEncoder<float>::load(file, norm);
    ThreadPool pool(2);
    Workspace<float> ws(&pool);
    enc.forward(cview(image), out, ws);
    CHECK(allocations_during([&] {
            for (int i = 0; i < 2; ++i) enc.forward(cview(image), out, ws);
          }) == 0);
  }
#endif
}

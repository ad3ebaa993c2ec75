// SPDX-License-Identifier: BSD-3-Clause
// nn/ allocation discipline: after a warm-up call, the per-frame kernels make no heap allocation at all —
// counted at the C allocator itself, so Eigen's GEMM internals, std::thread machinery and operator new are covered.
//
// How: this test executable defines malloc/calloc/realloc/free/aligned_alloc/posix_memalign/memalign, which the
// dynamic linker resolves ahead of glibc's for the whole process, and forwards them to glibc's exported
// __libc_* entry points while counting calls inside a measured window. glibc only, and not under ASan/TSan (which
// interpose the allocator themselves); elsewhere the test reports itself skipped.
#include <atomic>
#include <cerrno>
#include <cstddef>
#include <random>

#include <catch2/catch.hpp>

#include "flowslam/nn/basic_encoder.hpp"
#include "flowslam/nn/convgru.hpp"
#include "flowslam/nn/correlation.hpp"
#include "flowslam/nn/layers/upsample.hpp"
#include "reference.hpp"

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define FLOWSLAM_NN_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define FLOWSLAM_NN_SANITIZED 1
#endif

#if defined(__GLIBC__) && !defined(FLOWSLAM_NN_SANITIZED)
#define FLOWSLAM_NN_COUNT_MALLOC 1

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  count();
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  count();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* aligned_alloc(std::size_t a, std::size_t n) {
  count();
  return __libc_memalign(a, n);
}
void* memalign(std::size_t a, std::size_t n) {
  count();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  count();
  void* p = __libc_memalign(a, n);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}
#endif

using namespace flowslam;
using namespace flowslam::nn_test;

namespace {

/// Heap allocations made while `f` runs.
template <class F>
long allocations_during(F&& f) {
#ifdef FLOWSLAM_NN_COUNT_MALLOC
  g_allocations.store(0);
  g_counting.store(true);
  f();
  g_counting.store(false);
  return g_allocations.load();
#else
  f();
  return -1;
#endif
}

}  // namespace

TEST_CASE("the allocator counter sees allocations", "[nn][alloc]") {
#ifndef FLOWSLAM_NN_COUNT_MALLOC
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
#ifndef FLOWSLAM_NN_COUNT_MALLOC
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
#ifndef FLOWSLAM_NN_COUNT_MALLOC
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

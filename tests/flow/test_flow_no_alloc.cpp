// SPDX-License-Identifier: BSD-3-Clause
// FlowGRUNet allocation discipline: after a warm-up pair, prepare + estimate (all iterations and the upsampling)
// make no heap allocation, counted at the C allocator (same interposition as tests/nn/test_no_alloc.cpp; glibc,
// no sanitizers).
#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/flow/flow_gru.hpp"
#include "model_files.hpp"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define FLOWSLAM_FLOW_SANITIZED 1
#endif
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define FLOWSLAM_FLOW_SANITIZED 1
#endif
#endif

#if defined(__GLIBC__) && !defined(FLOWSLAM_FLOW_SANITIZED)
#define FLOWSLAM_FLOW_COUNT_MALLOC 1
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

TEST_CASE("FlowGRUNet allocates nothing per pair once warmed up", "[flow][gru][alloc]") {
#ifndef FLOWSLAM_FLOW_COUNT_MALLOC
  WARN("SKIPPED: allocation counting needs glibc without sanitizers");
  return;
#else
  FLOWSLAM_REQUIRE_FLOW_MODEL(files);
  FlowGRUNet net(files.first);
  net.set_iterations(6, false);
  const int w = 320;
  const int h = 240;
  std::mt19937 rng(3);
  std::vector<std::uint8_t> a(static_cast<std::size_t>(w * h)), b(a.size());
  for (auto& v : a) v = static_cast<std::uint8_t>(rng() & 0xFF);
  for (std::size_t i = 0; i < b.size(); ++i) b[i] = a[(i + 3) % a.size()];
  FlowGRUNet::FrameFeatures fa, fb;
  FlowField out;
  net.prepare(GrayImageView(a.data(), w, h), fa);
  net.prepare(GrayImageView(b.data(), w, h), fb);
  net.estimate(fa, fb, out);  // warm-up
  const std::size_t ws_before = net.workspace_allocations();
  g_allocations.store(0);
  g_counting.store(true);
  net.prepare(GrayImageView(b.data(), w, h), fb);
  net.estimate(fa, fb, out);
  net.estimate(fb, fa, out);
  g_counting.store(false);
  CHECK(g_allocations.load() == 0);
  CHECK(net.workspace_allocations() == ws_before);
  CHECK(out.iterations == 6);
  // the counter itself works
  g_allocations.store(0);
  g_counting.store(true);
  auto* v = new std::vector<float>(10);
  g_counting.store(false);
  delete v;
  CHECK(g_allocations.load() == 2);
#endif
}

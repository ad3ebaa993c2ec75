// SPDX-License-Identifier: BSD-3-Clause
// Test support: counts heap allocations at the C allocator itself, so Eigen's GEMM internals, std::thread machinery
// and operator new are all seen.
//
// How: the including executable defines malloc/calloc/realloc/free/aligned_alloc/posix_memalign/memalign, which the
// dynamic linker resolves ahead of glibc's for the whole process, and forwards them to glibc's exported __libc_*
// entry points while counting calls inside a measured window. glibc only, and not under ASan/TSan (which interpose
// the allocator themselves): there FLOWSLAM_TEST_COUNTS_MALLOC stays undefined and allocations_during returns −1.
// Include it in ONE translation unit per test executable (it defines the allocator's symbols).
#pragma once

#include <atomic>
#include <cerrno>
#include <cstddef>

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define FLOWSLAM_TEST_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define FLOWSLAM_TEST_SANITIZED 1
#endif

#if defined(__GLIBC__) && !defined(FLOWSLAM_TEST_SANITIZED)
#define FLOWSLAM_TEST_COUNTS_MALLOC 1

namespace flowslam::testing::detail {
inline std::atomic<bool> g_counting{false};
inline std::atomic<long> g_allocations{0};
inline void count_allocation() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace flowslam::testing::detail

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  flowslam::testing::detail::count_allocation();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  flowslam::testing::detail::count_allocation();
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  flowslam::testing::detail::count_allocation();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* aligned_alloc(std::size_t a, std::size_t n) {
  flowslam::testing::detail::count_allocation();
  return __libc_memalign(a, n);
}
void* memalign(std::size_t a, std::size_t n) {
  flowslam::testing::detail::count_allocation();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  flowslam::testing::detail::count_allocation();
  void* p = __libc_memalign(a, n);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}
#endif

namespace flowslam::testing {

/// Heap allocations made while `f` runs (−1 where they cannot be counted).
template <class F>
long allocations_during(F&& f) {
#ifdef FLOWSLAM_TEST_COUNTS_MALLOC
  detail::g_allocations.store(0);
  detail::g_counting.store(true);
  f();
  detail::g_counting.store(false);
  return detail::g_allocations.load();
#else
  f();
  return -1;
#endif
}

}  // namespace flowslam::testing

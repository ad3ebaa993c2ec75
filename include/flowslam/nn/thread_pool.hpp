// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn: a small persistent thread pool for the nn/ kernels (no allocation per parallel loop).
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <type_traits>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A fixed set of worker threads that run the tasks of one parallel loop at a time.
///
/// Determinism: the kernels split their work into tasks whose boundaries do not depend on the number of threads
/// (e.g. convolution tiles of whole output rows) and each task writes only its own outputs, so results are
/// bit-identical for any pool size — only which thread runs a task varies.
///
/// `parallel_for` stores a pointer to the caller's callable (no std::function, no allocation) and the calling
/// thread takes part as slot 0. One loop runs at a time: a nested or concurrent `parallel_for` on the same pool
/// throws flowslam::Error (give each concurrent caller its own pool). Tasks must not throw.
/// Threading stays an explicit run-time choice of the caller; no flowslam header defines `EIGEN_USE_THREADS` or
/// enables Eigen's own OpenMP GEMM paths (the GEMM wrapper always runs Eigen's sequential kernel).
class ThreadPool {
 public:
  /// `num_threads` ≥ 1 threads in total, the caller included (so `num_threads - 1` workers are started).
  explicit ThreadPool(int num_threads) {
    if (num_threads < 1) throw Error("ThreadPool: num_threads must be at least 1, got " + std::to_string(num_threads));
    workers_.reserve(static_cast<std::size_t>(num_threads - 1));
    for (int i = 1; i < num_threads; ++i) workers_.emplace_back([this, i] { worker_loop(i); });
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : workers_) t.join();
  }

  /// Total number of threads, the caller included.
  [[nodiscard]] int size() const noexcept { return static_cast<int>(workers_.size()) + 1; }

  /// Runs `f(task, slot)` for task = 0 … n_tasks−1 and returns when all have finished. `slot` ∈ [0, size()) names
  /// the thread running the task (for per-thread scratch); two tasks never run on the same slot at once.
  template <class F>
  void parallel_for(std::int64_t n_tasks, F&& f) {
    if (n_tasks <= 0) return;
    using Fn = std::remove_reference_t<F>;
    if (workers_.empty() || n_tasks == 1) {
      for (std::int64_t t = 0; t < n_tasks; ++t) f(t, 0);
      return;
    }
    if (running_.exchange(true, std::memory_order_acquire))
      throw Error("ThreadPool::parallel_for: the pool is already running a loop (nested or concurrent use)");
    {
      std::lock_guard<std::mutex> lock(mutex_);
      fn_ = static_cast<const void*>(&f);
      invoke_ = [](const void* p, std::int64_t task, int slot) { (*static_cast<Fn*>(const_cast<void*>(p)))(task, slot); };
      n_tasks_ = n_tasks;
      next_.store(0, std::memory_order_relaxed);
      busy_ = static_cast<int>(workers_.size());
      ++generation_;
    }
    wake_.notify_all();
    run_tasks(0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return busy_ == 0; });
    fn_ = nullptr;
    running_.store(false, std::memory_order_release);
  }

 private:
  void run_tasks(int slot) {
    for (;;) {
      const std::int64_t t = next_.fetch_add(1, std::memory_order_relaxed);
      if (t >= n_tasks_) return;
      invoke_(fn_, t, slot);
    }
  }

  void worker_loop(int slot) {
    std::uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      run_tasks(slot);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        --busy_;
      }
      done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable done_;
  bool stop_ = false;
  std::uint64_t generation_ = 0;
  int busy_ = 0;
  const void* fn_ = nullptr;
  void (*invoke_)(const void*, std::int64_t, int) = nullptr;
  std::int64_t n_tasks_ = 0;
  std::atomic<std::int64_t> next_{0};
  std::atomic<bool> running_{false};
};

/// Runs `f(task, slot)` over `n_tasks` on `pool`, or inline on slot 0 when `pool` is null.
template <class F>
inline void parallel_for(ThreadPool* pool, std::int64_t n_tasks, F&& f) {
  if (pool != nullptr) {
    pool->parallel_for(n_tasks, f);
  } else {
    for (std::int64_t t = 0; t < n_tasks; ++t) f(t, 0);
  }
}

FLOWSLAM_END_NAMESPACE

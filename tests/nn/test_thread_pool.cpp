// SPDX-License-Identifier: BSD-3-Clause
// nn/ ThreadPool: every task exactly once, slots in range, repeated loops, refused nested use; and explicit
// instantiation of the nn/ class templates (every member compiled once, for float and double).
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/nn/nn.hpp"

template class flowslam::Conv2d<float>;
template class flowslam::Conv2d<double>;
template class flowslam::ResidualBlock<float>;
template class flowslam::ResidualBlock<double>;
template class flowslam::ConvGru<float>;
template class flowslam::ConvGru<double>;
template class flowslam::CorrPyramid<float>;
template class flowslam::CorrPyramid<double>;
template class flowslam::BasicEncoder<float>;
template class flowslam::BasicEncoder<double>;
template class flowslam::Workspace<float>;
template class flowslam::Workspace<double>;

using namespace flowslam;

TEST_CASE("ThreadPool runs every task exactly once on a valid slot", "[nn][threads]") {
  for (const int threads : {1, 2, 4}) {
    ThreadPool pool(threads);
    CHECK(pool.size() == threads);
    for (int round = 0; round < 20; ++round) {  // the workers are reused across loops
      const std::int64_t n = 1 + round * 7;
      std::vector<std::atomic<int>> hits(static_cast<std::size_t>(n));
      std::atomic<bool> bad_slot{false};
      pool.parallel_for(n, [&](std::int64_t t, int slot) {
        hits[static_cast<std::size_t>(t)].fetch_add(1);
        if (slot < 0 || slot >= threads) bad_slot = true;
      });
      for (const auto& h : hits) REQUIRE(h.load() == 1);
      CHECK_FALSE(bad_slot.load());
    }
  }
  CHECK_THROWS_WITH(ThreadPool(0), Catch::Contains("at least 1"));
}

TEST_CASE("ThreadPool refuses a nested loop instead of deadlocking", "[nn][threads]") {
  ThreadPool pool(2);
  std::atomic<int> refused{0};
  pool.parallel_for(32, [&](std::int64_t, int slot) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    if (slot != 0) return;  // only the calling thread may throw and catch here
    try {
      pool.parallel_for(2, [](std::int64_t, int) {});
    } catch (const Error&) {
      refused.fetch_add(1);
    }
  });
  CHECK(refused.load() > 0);
  int after = 0;
  pool.parallel_for(4, [&](std::int64_t, int) { /* usable again */ });
  pool.parallel_for(1, [&](std::int64_t, int) { ++after; });
  CHECK(after == 1);
}

// SPDX-License-Identifier: BSD-3-Clause
// FlowGRUNet allocation discipline: after a warm-up pair, prepare + estimate (all iterations and the upsampling)
// make no heap allocation, counted at the C allocator (tests/support/alloc_counter.hpp; glibc,
// no sanitizers).
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/flow/flow_gru.hpp"
#include "model_files.hpp"
#include "support/alloc_counter.hpp"

using namespace flowslam;

TEST_CASE("FlowGRUNet allocates nothing per pair once warmed up", "[flow][gru][alloc]") {
#ifndef FLOWSLAM_TEST_COUNTS_MALLOC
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
  CHECK(flowslam::testing::allocations_during([&] {
          net.prepare(GrayImageView(b.data(), w, h), fb);
          net.estimate(fa, fb, out);
          net.estimate(fb, fa, out);
        }) == 0);
  CHECK(net.workspace_allocations() == ws_before);
  CHECK(out.iterations == 6);
  // the counter itself works
  std::vector<float>* v = nullptr;
  CHECK(flowslam::testing::allocations_during([&] { v = new std::vector<float>(10); }) == 2);
  delete v;
#endif
}

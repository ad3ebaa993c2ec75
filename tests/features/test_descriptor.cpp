// SPDX-License-Identifier: BSD-3-Clause
// Tests: the 256-bit descriptor, its byte layout and the Hamming distance.
#include <random>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>

#include "flowslam/features/descriptor.hpp"

using flowslam::Descriptor;
using flowslam::hamming_distance;

namespace {

Descriptor random_descriptor(std::mt19937_64& rng) {
  Descriptor d;
  for (auto& b : d.bytes) b = static_cast<std::uint8_t>(rng() & 0xFFu);
  return d;
}

int naive_distance(const Descriptor& a, const Descriptor& b) {
  int n = 0;
  for (int i = 0; i < flowslam::kDescriptorBits; ++i) n += a.bit(i) != b.bit(i) ? 1 : 0;
  return n;
}

}  // namespace

TEST_CASE("Hamming distance equals a naive bit count and OpenCV's NORM_HAMMING", "[features][descriptor]") {
  std::mt19937_64 rng(42);
  std::vector<Descriptor> a, b;
  for (int i = 0; i < 200; ++i) {
    a.push_back(random_descriptor(rng));
    // Some pairs close (few flipped bits), some random.
    Descriptor c = i % 2 == 0 ? a.back() : random_descriptor(rng);
    for (int k = 0; k < i % 7; ++k) {
      const int bit = static_cast<int>(rng() % 256);
      c.set_bit(bit, !c.bit(bit));
    }
    b.push_back(c);
  }
  const cv::Mat ma = flowslam::as_mat(a), mb = flowslam::as_mat(b);
  REQUIRE(ma.rows == 200);
  REQUIRE(ma.cols == 32);
  int mismatches_naive = 0, mismatches_cv = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const int d = hamming_distance(a[i], b[i]);
    mismatches_naive += d != naive_distance(a[i], b[i]) ? 1 : 0;
    const int row = static_cast<int>(i);
    mismatches_cv += d != static_cast<int>(cv::norm(ma.row(row), mb.row(row), cv::NORM_HAMMING)) ? 1 : 0;
  }
  CHECK(mismatches_naive == 0);
  CHECK(mismatches_cv == 0);
  CHECK(hamming_distance(a[0], a[0]) == 0);
  Descriptor zero, ones;
  for (auto& byte : ones.bytes) byte = 0xFF;
  CHECK(hamming_distance(zero, ones) == 256);
  static_assert(flowslam::hamming_distance(Descriptor{}, Descriptor{}) == 0, "constexpr Hamming distance");
}

TEST_CASE("Descriptor bits follow OpenCV's byte layout", "[features][descriptor]") {
  Descriptor d;
  d.set_bit(0, true);
  d.set_bit(9, true);
  d.set_bit(255, true);
  CHECK(d.bytes[0] == 0x01);
  CHECK(d.bytes[1] == 0x02);
  CHECK(d.bytes[31] == 0x80);
  CHECK(d.bit(9));
  CHECK_FALSE(d.bit(8));
  d.set_bit(9, false);
  CHECK(d.bytes[1] == 0x00);

  cv::Mat m(3, 32, CV_8UC1);
  cv::randu(m, 0, 256);
  const auto v = flowslam::descriptors_from_mat(m);
  REQUIRE(v.size() == 3);
  CHECK(v[1] == flowslam::descriptor_from_row(m, 1));
  for (int i = 0; i < 32; ++i) CHECK(v[2].bytes[static_cast<std::size_t>(i)] == m.at<std::uint8_t>(2, i));
  // The view round-trips and aliases the vector.
  const cv::Mat view = flowslam::as_mat(v);
  CHECK(view.data == v.front().bytes.data());
  CHECK(cv::norm(view, m, cv::NORM_INF) == 0.0);
  CHECK(flowslam::descriptors_from_mat(cv::Mat()).empty());
  CHECK_THROWS_AS(flowslam::descriptors_from_mat(cv::Mat(2, 16, CV_8UC1)), flowslam::Error);
}

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: the 256-bit binary (rBRIEF) descriptor, its Hamming distance and ORB-SLAM3's thresholds.
#pragma once

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Bits in an ORB descriptor: 256 binary intensity tests (Rublee et al. 2011, "ORB: an efficient
/// alternative to SIFT or SURF", §4; ORB-SLAM3 `ORBextractor.cc`).
inline constexpr int kDescriptorBits = 256;
/// Bytes in an ORB descriptor (32, the row width of OpenCV's and ORB-SLAM3's descriptor matrices).
inline constexpr int kDescriptorBytes = kDescriptorBits / 8;

/// ORB-SLAM3 `ORBmatcher::TH_LOW`: the strict Hamming threshold (initialization, bag-of-words, triangulation,
/// fusion; spec §3).
inline constexpr int kHammingThLow = 50;
/// ORB-SLAM3 `ORBmatcher::TH_HIGH`: the loose Hamming threshold (matching by projection; spec §3).
inline constexpr int kHammingThHigh = 100;

/// A 256-bit binary descriptor in OpenCV's byte layout: test i is bit (i % 8) of byte i / 8, so that a row of a
/// `cv::ORB` / ORB-SLAM3 descriptor matrix (and a DBoW2 `ORBvoc.txt` word) maps onto it byte for byte.
struct Descriptor {
  alignas(8) std::array<std::uint8_t, kDescriptorBytes> bytes{};

  /// Test i (0 ≤ i < 256).
  [[nodiscard]] constexpr bool bit(int i) const noexcept {
    return ((bytes[static_cast<std::size_t>(i >> 3)] >> (i & 7)) & 1U) != 0U;
  }
  /// Sets test i to `value`.
  constexpr void set_bit(int i, bool value) noexcept {
    auto& b = bytes[static_cast<std::size_t>(i >> 3)];
    const auto mask = static_cast<std::uint8_t>(1U << (i & 7));
    b = value ? static_cast<std::uint8_t>(b | mask) : static_cast<std::uint8_t>(b & ~mask);
  }
  /// The descriptor as four 64-bit words (the layout the Hamming kernel uses; the word order carries no meaning).
  [[nodiscard]] constexpr std::array<std::uint64_t, 4> words() const noexcept {
    return std::bit_cast<std::array<std::uint64_t, 4>>(bytes);
  }

  friend constexpr bool operator==(const Descriptor&, const Descriptor&) = default;
};
static_assert(sizeof(Descriptor) == kDescriptorBytes, "Descriptor must be exactly 32 packed bytes");

namespace detail {
/// Bits set in a 64-bit word. With -mpopcnt (or -march=native) std::popcount is the `popcnt` instruction; without it
/// GCC emits a call to libgcc's __popcountdi2, which showed up in the tracker's profile, so the portable build uses
/// the inlined SWAR count instead (Hacker's Delight §5-1: 12 operations, no call, no table).
[[nodiscard]] constexpr int popcount64(std::uint64_t x) noexcept {
#if defined(__POPCNT__)
  return std::popcount(x);
#else
  x = x - ((x >> 1) & 0x5555555555555555ULL);
  x = (x & 0x3333333333333333ULL) + ((x >> 2) & 0x3333333333333333ULL);
  x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0FULL;
  return static_cast<int>((x * 0x0101010101010101ULL) >> 56);
#endif
}
}  // namespace detail

/// Hamming distance (number of differing tests, 0–256): four XORs and population counts (detail::popcount64).
[[nodiscard]] constexpr int hamming_distance(const Descriptor& a, const Descriptor& b) noexcept {
  const auto wa = a.words();
  const auto wb = b.words();
  return detail::popcount64(wa[0] ^ wb[0]) + detail::popcount64(wa[1] ^ wb[1]) + detail::popcount64(wa[2] ^ wb[2]) +
         detail::popcount64(wa[3] ^ wb[3]);
}

/// Row `row` of an N×32 CV_8UC1 descriptor matrix (cv::ORB, ORB-SLAM3) as a Descriptor.
[[nodiscard]] inline Descriptor descriptor_from_row(const cv::Mat& m, int row) {
  FLOWSLAM_ASSERT(m.type() == CV_8UC1 && m.cols == kDescriptorBytes && row >= 0 && row < m.rows,
                  "descriptor_from_row: expected an N x 32 CV_8UC1 matrix and a row inside it");
  Descriptor d;
  std::memcpy(d.bytes.data(), m.ptr<std::uint8_t>(row), kDescriptorBytes);
  return d;
}

/// All rows of an N×32 CV_8UC1 descriptor matrix (an empty matrix gives an empty vector).
[[nodiscard]] inline std::vector<Descriptor> descriptors_from_mat(const cv::Mat& m) {
  std::vector<Descriptor> out;
  if (m.empty()) return out;
  if (m.type() != CV_8UC1 || m.cols != kDescriptorBytes) {
    throw Error("descriptors_from_mat: expected an N x 32 CV_8UC1 matrix, got " + std::to_string(m.rows) + " x " +
                std::to_string(m.cols) + " of type " + std::to_string(m.type()));
  }
  out.resize(static_cast<std::size_t>(m.rows));
  for (int r = 0; r < m.rows; ++r) std::memcpy(out[static_cast<std::size_t>(r)].bytes.data(), m.ptr(r), kDescriptorBytes);
  return out;
}

/// A non-owning N×32 CV_8UC1 view of `d` (for cv::BFMatcher and friends); valid while `d` is neither resized
/// nor destroyed. Descriptor is 32 packed bytes, so the vector is one contiguous matrix.
[[nodiscard]] inline cv::Mat as_mat(const std::vector<Descriptor>& d) {
  if (d.empty()) return cv::Mat(0, kDescriptorBytes, CV_8UC1);
  // cv::Mat has no const data constructor; the view is meant for reading.
  return cv::Mat(static_cast<int>(d.size()), kDescriptorBytes, CV_8UC1,
                 const_cast<std::uint8_t*>(d.front().bytes.data()));
}

FLOWSLAM_END_NAMESPACE

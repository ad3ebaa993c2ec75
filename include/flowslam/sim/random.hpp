// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: seeded, platform-independent random numbers for the generator (no std distributions).
#pragma once

#include <cmath>
#include <cstdint>
#include <string_view>

#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mix used as a counter-based hash.
[[nodiscard]] constexpr std::uint64_t mix64(std::uint64_t x) noexcept {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

/// Hash of a seed and up to three integer coordinates (counter-based: order- and thread-independent).
[[nodiscard]] constexpr std::uint64_t hash_coords(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0,
                                                  std::uint64_t c = 0) noexcept {
  return mix64(mix64(mix64(seed ^ mix64(a)) ^ (b * 0xD6E8FEB86659FD93ULL)) ^ (c * 0xA0761D6478BD642FULL));
}

/// Uniform in [0, 1) from the top 24 bits of a hash (exactly representable as float).
[[nodiscard]] constexpr float hash_unit_float(std::uint64_t h) noexcept {
  return static_cast<float>(h >> 40) * (1.0f / 16777216.0f);
}

/// FNV-1a of a string, used to derive a sequence's default seed from its name.
[[nodiscard]] constexpr std::uint64_t hash_string(std::string_view s) noexcept {
  std::uint64_t h = 0xCBF29CE484222325ULL;
  for (const char ch : s) {
    h ^= static_cast<unsigned char>(ch);
    h *= 0x100000001B3ULL;
  }
  return h;
}

/// Small sequential generator (SplitMix64 stream). Distributions are written here so that the output
/// does not depend on the standard library's implementation-defined std::*_distribution.
class Rng {
 public:
  explicit constexpr Rng(std::uint64_t seed) noexcept : state_(seed) {}

  constexpr std::uint64_t next() noexcept {
    state_ += 0x9E3779B97F4A7C15ULL;
    return mix64(state_);
  }
  /// Uniform in [0, 1).
  double uniform() noexcept { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [lo, hi] (inclusive).
  int uniform_int(int lo, int hi) noexcept {
    const auto span = static_cast<std::uint64_t>(hi - lo + 1);
    return lo + static_cast<int>(next() % span);
  }
  /// Standard normal by Box–Muller.
  double normal() noexcept {
    const double u1 = 1.0 - uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  /// A child stream, decorrelated from this one.
  Rng fork(std::uint64_t salt) noexcept { return Rng(mix64(next() ^ mix64(salt))); }

 private:
  std::uint64_t state_;
};

}  // namespace sim
FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/features: ORB-SLAM3's ORB extractor (FAST per cell, quadtree distribution, intensity-centroid
// orientation, rBRIEF on the blurred level), ORB-SLAM3 v1.0 `ORBextractor.cc`, spec §2.1–2.3.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/features/concepts.hpp"
#include "flowslam/features/descriptor.hpp"
#include "flowslam/features/fast_cells.hpp"
#include "flowslam/features/keypoint.hpp"
#include "flowslam/features/pyramid.hpp"
#include "flowslam/features/quadtree.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

namespace detail {

/// ORB-SLAM3 `PATCH_SIZE` = 31: the described (and orientation) patch diameter at each level.
inline constexpr int kOrbPatchSize = 31;
/// ORB-SLAM3 `HALF_PATCH_SIZE` = 15: the radius of the intensity-centroid disc.
inline constexpr int kOrbHalfPatch = kOrbPatchSize / 2;
static_assert(kOrbPatchSize % 2 == 1, "the patch must be odd so that it has a centre pixel");

/// Half-widths of the rows of the radius-15 disc: row v (|v| ≤ 15) spans u ∈ [−e[v], e[v]] (ORB-SLAM3 `umax`).
///
/// Rows below the 45° diagonal (v < ceil(15·√2/2) = 11) take round(√(15² − v²)); the rows above it are their
/// mirror image across the diagonal, e[v] = max{u < 11 : e[u] ≥ v}, so that the disc is exactly symmetric
/// under x ↔ y and a 90° rotation of the image rotates the centroid by exactly 90° (Rublee et al. 2011, §3.2;
/// spec §2.3 "forced to be symmetric").
[[nodiscard]] inline const std::array<int, kOrbHalfPatch + 1>& disc_row_extents() {
  static const std::array<int, kOrbHalfPatch + 1> extents = [] {
    std::array<int, kOrbHalfPatch + 1> e{};
    const int r = kOrbHalfPatch;
    const int v_diag = static_cast<int>(std::ceil(r * std::sqrt(2.0) / 2.0));
    for (int v = 0; v < v_diag; ++v) {
      e[static_cast<std::size_t>(v)] = static_cast<int>(std::lround(std::sqrt(double(r * r - v * v))));
    }
    for (int v = v_diag; v <= r; ++v) {
      int u_max = 0;
      for (int u = 0; u < v_diag; ++u) {
        if (e[static_cast<std::size_t>(u)] >= v) u_max = u;
      }
      e[static_cast<std::size_t>(v)] = u_max;
    }
    return e;
  }();
  return extents;
}

/// The intensity-centroid moments m01 = Σ v·I(x+u, y+v) and m10 = Σ u·I(x+u, y+v) over the disc of radius 15
/// around `c` (rows `step` bytes apart), scalar: the reference of `intensity_centroid_moments`.
inline void intensity_centroid_moments_scalar(const std::uint8_t* c, std::ptrdiff_t step, int& m01, int& m10) {
  const auto& ext = disc_row_extents();
  m10 = 0;
  m01 = 0;
  for (int u = -kOrbHalfPatch; u <= kOrbHalfPatch; ++u) m10 += u * c[u];
  for (int v = 1; v <= kOrbHalfPatch; ++v) {
    // Rows +v and −v together: their difference feeds m01, their sum m10.
    const std::uint8_t* below = c + v * step;
    const std::uint8_t* above = c - v * step;
    const int d = ext[static_cast<std::size_t>(v)];
    int diff = 0;
    for (int u = -d; u <= d; ++u) {
      diff += below[u] - above[u];
      m10 += u * (below[u] + above[u]);
    }
    m01 += v * diff;
  }
}

#if defined(__SSE2__)
/// Per disc row v (0–15), the int16 weights of the 32 columns u = −15..16: u (for m10) and v (for m01) inside the
/// row's extent, 0 outside.
struct CentroidWeights {
  alignas(16) std::int16_t u[kOrbHalfPatch + 1][32];
  alignas(16) std::int16_t v[kOrbHalfPatch + 1][32];
  CentroidWeights() {
    const auto& ext = disc_row_extents();
    for (int r = 0; r <= kOrbHalfPatch; ++r) {
      for (int k = 0; k < 32; ++k) {
        const int col = k - kOrbHalfPatch;
        const bool in = std::abs(col) <= ext[static_cast<std::size_t>(r)];
        u[r][k] = static_cast<std::int16_t>(in ? col : 0);
        v[r][k] = static_cast<std::int16_t>(in ? r : 0);
      }
    }
  }
};
#endif

/// `intensity_centroid_moments_scalar` with SSE2 where available: the same integer sums (so the same moments),
/// 8 pixels per multiply-add, two disc rows at a time. Reads the 32 px u = −15..16 of each disc row, so it needs
/// one pixel more on the right; written for speed (the orientation of every kept keypoint).
inline void intensity_centroid_moments(const std::uint8_t* c, std::ptrdiff_t step, int& m01, int& m10) {
#if defined(__SSE2__)
  static const CentroidWeights w;
  const __m128i zero = _mm_setzero_si128();
  auto ld = [](const std::uint8_t* p) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)); };
  auto wt = [](const std::int16_t* p) { return _mm_load_si128(reinterpret_cast<const __m128i*>(p)); };
  __m128i acc10 = zero, acc01 = zero;
  {
    const __m128i lo = ld(c - kOrbHalfPatch), hi = ld(c - kOrbHalfPatch + 16);
    acc10 = _mm_add_epi32(acc10, _mm_madd_epi16(_mm_unpacklo_epi8(lo, zero), wt(w.u[0])));
    acc10 = _mm_add_epi32(acc10, _mm_madd_epi16(_mm_unpackhi_epi8(lo, zero), wt(w.u[0] + 8)));
    acc10 = _mm_add_epi32(acc10, _mm_madd_epi16(_mm_unpacklo_epi8(hi, zero), wt(w.u[0] + 16)));
    acc10 = _mm_add_epi32(acc10, _mm_madd_epi16(_mm_unpackhi_epi8(hi, zero), wt(w.u[0] + 24)));
  }
  for (int v = 1; v <= kOrbHalfPatch; ++v) {
    const std::uint8_t* below = c + v * step - kOrbHalfPatch;
    const std::uint8_t* above = c - v * step - kOrbHalfPatch;
    const __m128i b_lo = ld(below), b_hi = ld(below + 16), a_lo = ld(above), a_hi = ld(above + 16);
    const __m128i b[4] = {_mm_unpacklo_epi8(b_lo, zero), _mm_unpackhi_epi8(b_lo, zero), _mm_unpacklo_epi8(b_hi, zero),
                          _mm_unpackhi_epi8(b_hi, zero)};
    const __m128i a[4] = {_mm_unpacklo_epi8(a_lo, zero), _mm_unpackhi_epi8(a_lo, zero), _mm_unpacklo_epi8(a_hi, zero),
                          _mm_unpackhi_epi8(a_hi, zero)};
    for (int k = 0; k < 4; ++k) {
      acc10 = _mm_add_epi32(acc10, _mm_madd_epi16(_mm_add_epi16(b[k], a[k]), wt(w.u[v] + 8 * k)));
      acc01 = _mm_add_epi32(acc01, _mm_madd_epi16(_mm_sub_epi16(b[k], a[k]), wt(w.v[v] + 8 * k)));
    }
  }
  alignas(16) std::int32_t s10[4], s01[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(s10), acc10);
  _mm_store_si128(reinterpret_cast<__m128i*>(s01), acc01);
  m10 = s10[0] + s10[1] + s10[2] + s10[3];
  m01 = s01[0] + s01[1] + s01[2] + s01[3];
#else
  intensity_centroid_moments_scalar(c, step, m01, m10);
#endif
}

/// Intensity-centroid orientation (Rosin 1999; Rublee et al. 2011, §3.2) of the disc of radius 15 around pixel
/// (x, y) of `img`: θ = atan2(m01, m10) in degrees, [0, 360), with m_pq = Σ u^p v^q I(x+u, y+v) over the disc.
/// Uses cv::fastAtan2 (±0.3°) as ORB-SLAM3 and OpenCV's ORB do. Reads up to 15 px around (x, y) (16 to the right
/// where the image has that column, for the vectorised sums).
[[nodiscard]] inline float intensity_centroid_angle(const cv::Mat& img, int x, int y) {
  const std::uint8_t* c = img.ptr<std::uint8_t>(y) + x;
  const auto step = static_cast<std::ptrdiff_t>(img.step1());
  int m01 = 0, m10 = 0;
  if (x + kOrbHalfPatch + 1 < img.cols) {
    intensity_centroid_moments(c, step, m01, m10);
  } else {
    intensity_centroid_moments_scalar(c, step, m01, m10);
  }
  return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
}

/// cv::ORB's learned rBRIEF test pattern for 31-px patches (`bit_pattern_31`, which ORB-SLAM3 copied from OpenCV):
/// test i compares the blurred intensities at points 2i and 2i+1, bit i = I(p₂ᵢ) < I(p₂ᵢ₊₁), the points given
/// relative to the keypoint (x right, y down).
struct OrbPattern {
  alignas(32) float x[2 * kDescriptorBits] = {};
  alignas(32) float y[2 * kDescriptorBits] = {};
  float radius = 0.0f;  ///< the largest |p|
  bool valid = false;   ///< recovered and checked against cv::ORB::compute (see `orb_pattern`)
};

/// Empty asm that the optimiser cannot see through: keeps `v` a separately rounded product, so that
/// x·cos − y·sin is never fused into an FMA (cv::ORB, built for baseline x86-64, rounds both products).
template <typename T>
inline T rounded_product(T v) {
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__)) && defined(__SSE2__)
  __asm__("" : "+x"(v));
#elif defined(__GNUC__)
  __asm__("" : "+m"(v));
#endif
  return v;
}

#if defined(FLOWSLAM_FAST_AVX2)
/// The offsets iy·step + ix of `rbrief_describe`'s rotated points with AVX2, 8 at a time: the same float
/// operations, so the same offsets (fast_cells.hpp's dispatch: compiled by a target attribute, called only where
/// the CPU has AVX2).
__attribute__((target("avx2"))) inline void rbrief_offsets_avx2(const OrbPattern& pat, float a, float b, std::ptrdiff_t step,
                                                                 std::int32_t* ofs) {
  const __m256 va = _mm256_set1_ps(a), vb = _mm256_set1_ps(b), vstep = _mm256_set1_ps(static_cast<float>(step));
  for (int k = 0; k < 2 * kDescriptorBits; k += 8) {
    const __m256 px = _mm256_load_ps(pat.x + k), py = _mm256_load_ps(pat.y + k);
    __m256 xa = _mm256_mul_ps(px, va), yb = _mm256_mul_ps(py, vb), xb = _mm256_mul_ps(px, vb), ya = _mm256_mul_ps(py, va);
    __asm__("" : "+x"(xa), "+x"(yb), "+x"(xb), "+x"(ya));  // as rounded_product: no FMA
    const __m256i ix = _mm256_cvtps_epi32(_mm256_sub_ps(xa, yb)), iy = _mm256_cvtps_epi32(_mm256_add_ps(xb, ya));
    const __m256 o = _mm256_add_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(iy), vstep), _mm256_cvtepi32_ps(ix));
    _mm256_store_si256(reinterpret_cast<__m256i*>(ofs + k), _mm256_cvtps_epi32(o));
  }
}
#endif

/// The rBRIEF descriptor of the keypoint at `center` (a pixel of the blurred level, rows `step` bytes apart) with
/// orientation `angle_deg`, computed as cv::ORB's `computeOrbDescriptors` (WTA_K = 2) does: the pattern rotated
/// by a = cos θ, b = sin θ in float (θ = angle · (float)(π/180)), each point at (round(x·a − y·b), round(x·b + y·a))
/// (cvRound: nearest, ties to even), bit i = I(p₂ᵢ) < I(p₂ᵢ₊₁) at bit i % 8 of byte i / 8. The rotation and the
/// comparisons are vectorised with SSE2 (and the rotation with AVX2 where the CPU has it): the same float
/// operations in the same order, so the same offsets. cv::ORB's build computes cos and sin with glibc's sincosf,
/// which gives the same values as the cosf and sinf used here (checked for every float angle in [0, 2π]). Written
/// for speed, replacing a cv::ORB::compute call per level (its image copy, border and bookkeeping).
inline void rbrief_describe(const std::uint8_t* center, std::ptrdiff_t step, float angle_deg, const OrbPattern& pat,
                            std::uint8_t* desc) {
  constexpr int kPoints = 2 * kDescriptorBits;
  const float theta = angle_deg * static_cast<float>(CV_PI / 180.f);
  const float a = std::cos(theta), b = std::sin(theta);
  alignas(32) std::int32_t ofs[kPoints];
#if defined(__SSE2__)
#if defined(FLOWSLAM_FAST_AVX2)
  if (fast_avx2_available()) {
    rbrief_offsets_avx2(pat, a, b, step, ofs);
  } else
#endif
  {
    const __m128 va = _mm_set1_ps(a), vb = _mm_set1_ps(b), vstep = _mm_set1_ps(static_cast<float>(step));
    for (int k = 0; k < kPoints; k += 4) {
      const __m128 px = _mm_load_ps(pat.x + k), py = _mm_load_ps(pat.y + k);
      const __m128 xa = rounded_product(_mm_mul_ps(px, va)), yb = rounded_product(_mm_mul_ps(py, vb));
      const __m128 xb = rounded_product(_mm_mul_ps(px, vb)), ya = rounded_product(_mm_mul_ps(py, va));
      const __m128i ix = _mm_cvtps_epi32(_mm_sub_ps(xa, yb)), iy = _mm_cvtps_epi32(_mm_add_ps(xb, ya));
      // iy·step + ix: integers well below 2^24, exact in float.
      const __m128 o = _mm_add_ps(_mm_mul_ps(_mm_cvtepi32_ps(iy), vstep), _mm_cvtepi32_ps(ix));
      _mm_store_si128(reinterpret_cast<__m128i*>(ofs + k), _mm_cvtps_epi32(o));
    }
  }
  alignas(16) std::uint8_t t0[kDescriptorBits], t1[kDescriptorBits];
  for (int i = 0; i < kDescriptorBits; ++i) {
    t0[i] = center[ofs[2 * i]];
    t1[i] = center[ofs[2 * i + 1]];
  }
  const __m128i zero = _mm_setzero_si128();
  for (int i = 0; i < kDescriptorBits; i += 16) {
    const __m128i v0 = _mm_load_si128(reinterpret_cast<const __m128i*>(t0 + i));
    const __m128i v1 = _mm_load_si128(reinterpret_cast<const __m128i*>(t1 + i));
    // v0 < v1 ⟺ v1 − v0 (saturated) ≠ 0.
    const auto bits = static_cast<unsigned>(~_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(v1, v0), zero))) & 0xFFFFU;
    desc[i / 8] = static_cast<std::uint8_t>(bits & 0xFFU);
    desc[i / 8 + 1] = static_cast<std::uint8_t>(bits >> 8);
  }
#else
  for (int k = 0; k < kPoints; ++k) {
    const float xa = rounded_product(pat.x[k] * a), yb = rounded_product(pat.y[k] * b);
    const float xb = rounded_product(pat.x[k] * b), ya = rounded_product(pat.y[k] * a);
    ofs[k] = cvRound(xb + ya) * static_cast<int>(step) + cvRound(xa - yb);
  }
  for (int i = 0; i < kDescriptorBytes; ++i) {
    int byte = 0;
    for (int j = 0; j < 8; ++j) byte |= (center[ofs[16 * i + 2 * j]] < center[ofs[16 * i + 2 * j + 1]] ? 1 : 0) << j;
    desc[i] = static_cast<std::uint8_t>(byte);
  }
#endif
}

/// cv::ORB's descriptor blur: GaussianBlur 7×7, σ = 2, reflect-101 (ORB-SLAM3 `computeDescriptors` likewise), of
/// the part `roi` of `level`, into `out` (roi-sized). Where `level(roi)` is a view into a larger image (the
/// extractor's levels always are), the blur reads the real pixels around it, as cv::ORB's does (it pads the image it
/// is given from the pixels around it). cv::ORB always blurs such a view (of its padded copy); OpenCV blurs a whole
/// image by another, fixed-point path whose rounding differs, so a whole image is blurred here as a view into a
/// reflect-101 padded copy of it, like cv::ORB. The blurred value at a pixel does not depend on the view's extent
/// (tests/features checks it), so the extractor blurs only the box its keypoints sample.
inline void orb_blur(const cv::Mat& level, const cv::Rect& roi, cv::Mat& out) {
  const cv::Mat src = level(roi);
  if (src.isSubmatrix()) {
    cv::GaussianBlur(src, out, cv::Size(7, 7), 2, 2, cv::BORDER_REFLECT_101);
    return;
  }
  constexpr int b = 3;  // the blur's reach
  cv::Mat padded;
  cv::copyMakeBorder(src, padded, b, b, b, b, cv::BORDER_REFLECT_101);
  cv::GaussianBlur(padded(cv::Rect(b, b, src.cols, src.rows)), out, cv::Size(7, 7), 2, 2, cv::BORDER_REFLECT_101);
}

/// Recovers cv::ORB's 31-px test pattern from cv::ORB::compute itself (flowslam neither re-types OpenCV's table nor
/// invents one; see docs/features.md), then checks it: own descriptors must equal cv::ORB's on a random image at
/// random angles, else `valid` stays false and the extractor describes through cv::ORB::compute.
///
/// Probes, all at angle 0 (no rotation: the points are the pattern itself), one keypoint per 64-px tile, offset k
/// from −24 to 24: a vertical step edge at dx = k (0 → 255, and 255 → 0), a horizontal one at dy = k, and for
/// tests whose two points share a column (row) the sign of a vertical (horizontal) ramp flipping at dx = k
/// (dy = k). The 7-tap blur keeps a step's two sides flat beyond 3 px and strictly monotone in between, so with
/// x₁ < x₂ the rising step sets the bit exactly for k ∈ [x₁ − 2, x₂ + 3] (likewise the falling one for x₁ > x₂,
/// and y); the flipping ramp 128 ± 7·dy blurs to 128 + 7·dy·σ(dx − k), whose sign changes between k = x and
/// k = x + 1 and whose values at different dy differ by ≥ 7·w₀ > 1 grey level, so the bit tells on which side of
/// the flip the shared column x lies.
inline OrbPattern probe_orb_pattern() {
  OrbPattern pat;
  constexpr int kTile = 64, kC = 32, kK = 24, kN = 2 * kK + 1;
  const cv::Ptr<cv::ORB> orb =
      cv::ORB::create(500, 1.2f, 1, FastCellGrid::kEdgeThreshold, 0, 2, cv::ORB::HARRIS_SCORE, kOrbPatchSize, 20);
  std::vector<std::vector<std::uint8_t>> bits(6, std::vector<std::uint8_t>(static_cast<std::size_t>(kN * kDescriptorBits)));
  for (int f = 0; f < 6; ++f) {
    cv::Mat img(kTile, kTile * kN, CV_8UC1);
    std::vector<cv::KeyPoint> kps;
    for (int t = 0; t < kN; ++t) {
      const int k = t - kK;
      for (int y = 0; y < kTile; ++y) {
        for (int x = 0; x < kTile; ++x) {
          const int dx = x - kC, dy = y - kC;
          int v = 0;
          switch (f) {
            case 0: v = dx >= k ? 255 : 0; break;
            case 1: v = dx >= k ? 0 : 255; break;
            case 2: v = dy >= k ? 255 : 0; break;
            case 3: v = dy >= k ? 0 : 255; break;
            case 4: v = 128 + 7 * dy * (dx >= k ? 1 : -1); break;
            default: v = 128 + 7 * dx * (dy >= k ? 1 : -1); break;
          }
          img.at<std::uint8_t>(y, t * kTile + x) = cv::saturate_cast<std::uint8_t>(v);
        }
      }
      kps.emplace_back(cv::Point2f(static_cast<float>(t * kTile + kC), static_cast<float>(kC)),
                       static_cast<float>(kOrbPatchSize), 0.0f, 0.0f, 0);
    }
    cv::Mat d;
    orb->compute(img, kps, d);
    if (d.rows != kN || d.cols != kDescriptorBytes) return pat;
    for (int t = 0; t < kN; ++t) {
      for (int i = 0; i < kDescriptorBits; ++i) {
        bits[static_cast<std::size_t>(f)][static_cast<std::size_t>(t * kDescriptorBits + i)] =
            static_cast<std::uint8_t>((d.at<std::uint8_t>(t, i / 8) >> (i % 8)) & 1);
      }
    }
  }
  auto bit = [&](int f, int t, int i) {
    return bits[static_cast<std::size_t>(f)][static_cast<std::size_t>(t * kDescriptorBits + i)] != 0;
  };
  // The offsets k where family f sets bit i: false unless they form one interval inside the probed range.
  auto interval = [&](int f, int i, int& lo, int& hi) {
    lo = kK + 1;
    hi = -kK - 1;
    int n = 0;
    for (int t = 0; t < kN; ++t) {
      if (!bit(f, t, i)) continue;
      lo = std::min(lo, t - kK);
      hi = std::max(hi, t - kK);
      ++n;
    }
    return n > 0 && n == hi - lo + 1 && lo > -kK && hi < kK;
  };
  auto any = [&](int f, int i) {
    for (int t = 0; t < kN; ++t) {
      if (bit(f, t, i)) return true;
    }
    return false;
  };
  // One coordinate of both points of test i from the rising (f) and falling (f + 1) steps; `same`: they are equal.
  auto coordinate = [&](int f, int i, int& c1, int& c2, bool& same) {
    int lo = 0, hi = 0;
    same = false;
    if (any(f, i)) {
      if (!interval(f, i, lo, hi) || any(f + 1, i)) return false;
      c1 = lo + 2;
      c2 = hi - 3;
      return c1 < c2;
    }
    if (any(f + 1, i)) {
      if (!interval(f + 1, i, lo, hi)) return false;
      c2 = lo + 2;
      c1 = hi - 3;
      return c1 > c2;
    }
    same = true;
    return true;
  };
  // The shared coordinate from a flipping ramp: bit == `before` for k ≤ c, == !before for k > c.
  auto shared = [&](int f, int i, bool before, int& c) {
    int t = 0;
    while (t < kN && bit(f, t, i) == before) ++t;
    c = t - 1 - kK;
    for (int u = t; u < kN; ++u) {
      if (bit(f, u, i) == before) return false;
    }
    return t > 0 && t < kN;
  };
  for (int i = 0; i < kDescriptorBits; ++i) {
    int x1 = 0, x2 = 0, y1 = 0, y2 = 0;
    bool same_x = false, same_y = false;
    if (!coordinate(0, i, x1, x2, same_x) || !coordinate(2, i, y1, y2, same_y)) return pat;
    if (same_x && same_y) return pat;  // two equal points: not a test
    if (same_x && !shared(4, i, y1 < y2, x1)) return pat;
    if (same_y && !shared(5, i, x1 < x2, y1)) return pat;
    if (same_x) x2 = x1;
    if (same_y) y2 = y1;
    const auto k = static_cast<std::size_t>(2 * i);
    pat.x[k] = static_cast<float>(x1);
    pat.y[k] = static_cast<float>(y1);
    pat.x[k + 1] = static_cast<float>(x2);
    pat.y[k + 1] = static_cast<float>(y2);
    pat.radius = std::max({pat.radius, std::hypot(pat.x[k], pat.y[k]), std::hypot(pat.x[k + 1], pat.y[k + 1])});
  }
  // The rotated points (|offset| ≤ round(radius) ≤ 19) must stay inside the level: keypoints lie ≥ 19 px inside.
  if (!(pat.radius < static_cast<float>(FastCellGrid::kEdgeThreshold))) return pat;

  // The check: a random image (with surroundings: a view into a larger one), keypoints at random positions down to
  // the 19-px margin and random angles, plus the axis angles; own blur + sampling against cv::ORB::compute.
  cv::RNG rng(0x0b5eU);
  cv::Mat big(240, 320, CV_8UC1);
  rng.fill(big, cv::RNG::UNIFORM, 0, 256);
  const cv::Mat img = big(cv::Rect(20, 20, 280, 200));
  std::vector<cv::KeyPoint> kps;
  const int m = FastCellGrid::kEdgeThreshold;
  for (int n = 0; n < 600; ++n) {
    const float angle = n < 8 ? 45.0f * static_cast<float>(n) : rng.uniform(0.0f, 360.0f);
    const int x = n % 3 == 0 ? m : rng.uniform(m, img.cols - m), y = n % 5 == 0 ? img.rows - m - 1 : rng.uniform(m, img.rows - m);
    kps.emplace_back(cv::Point2f(static_cast<float>(x), static_cast<float>(y)), static_cast<float>(kOrbPatchSize), angle, 0.0f, 0);
  }
  cv::Mat ref;
  std::vector<cv::KeyPoint> kept = kps;
  orb->compute(img, kept, ref);
  if (ref.rows != static_cast<int>(kps.size())) return pat;
  cv::Mat blurred;
  orb_blur(img, cv::Rect(0, 0, img.cols, img.rows), blurred);
  pat.valid = true;
  std::uint8_t d[kDescriptorBytes];
  for (std::size_t n = 0; n < kps.size() && pat.valid; ++n) {
    const int x = cvRound(kps[n].pt.x), y = cvRound(kps[n].pt.y);
    rbrief_describe(blurred.ptr<std::uint8_t>(y) + x, static_cast<std::ptrdiff_t>(blurred.step1()), kps[n].angle, pat, d);
    pat.valid = std::memcmp(d, ref.ptr<std::uint8_t>(static_cast<int>(n)), kDescriptorBytes) == 0;
  }
  return pat;
}

/// The pattern, recovered once per process (`probe_orb_pattern`, a few ms; thread-safe).
[[nodiscard]] inline const OrbPattern& orb_pattern() {
  static const OrbPattern pattern = probe_orb_pattern();
  return pattern;
}

}  // namespace detail

/// The `ORBextractor.*` settings (field names as io/settings.hpp's `OrbExtractorSettings`).
struct OrbExtractorConfig {
  int n_features = 1000;      ///< `ORBextractor.nFeatures`: the total budget over all levels
  double scale_factor = 1.2;  ///< `ORBextractor.scaleFactor`: s(l+1)/s(l), > 1
  int n_levels = 8;           ///< `ORBextractor.nLevels`
  int ini_th_fast = 20;       ///< `ORBextractor.iniThFAST`: FAST threshold tried first in each cell
  int min_th_fast = 7;        ///< `ORBextractor.minThFAST`: fallback where a cell has no corner at ini_th_fast

  /// The flow variants' extractor (paper §III; DESIGN.md): FAST corners at the original resolution only,
  /// with the same budget, cells, quadtree distribution, orientation and ORB descriptors.
  [[nodiscard]] static OrbExtractorConfig original_resolution_only(int n_features = 1000) {
    OrbExtractorConfig c;
    c.n_features = n_features;
    c.n_levels = 1;
    return c;
  }
  /// From any settings struct with the same five field names (io/settings.hpp's `OrbExtractorSettings`).
  template <typename Settings>
    requires requires(const Settings& s) {
      s.n_features;
      s.scale_factor;
      s.n_levels;
      s.ini_th_fast;
      s.min_th_fast;
    }
  [[nodiscard]] static OrbExtractorConfig from(const Settings& s) {
    OrbExtractorConfig c;
    c.n_features = s.n_features;
    c.scale_factor = s.scale_factor;
    c.n_levels = s.n_levels;
    c.ini_th_fast = s.ini_th_fast;
    c.min_th_fast = s.min_th_fast;
    return c;
  }
  friend bool operator==(const OrbExtractorConfig&, const OrbExtractorConfig&) = default;
};

/// ORB-SLAM3's ORB extractor.
///
/// Per frame (spec §2.1–2.3, numbers of ORB-SLAM3 v1.0's example settings):
/// 1. An `ImagePyramid` of `n_levels` (8) levels, s(l) = 1.2^l, each resized bilinearly from the previous one
///    and padded by a 19-px reflect-101 border (EDGE_THRESHOLD).
/// 2. Per level, FAST-9/16 with non-maximum suppression in square cells of nominal size W = 35 px over the
///    area [16, cols−16] × [16, rows−16] (16 = EDGE_THRESHOLD − 3), each cell window reaching 6 px into its
///    neighbours so that FAST's 3-px ring fits; threshold `ini_th_fast` (20), and `min_th_fast` (7) in cells
///    where that finds nothing (`FastCellGrid`). Corners lie in [19, cols−19) × [19, rows−19). ORB-SLAM3 calls
///    cv::FAST once or twice per cell; `detect_fast_cells_row` gives the same corners, in the same order, from
///    one vectorised FAST score map per cell row (see there; tests/features checks it against the literal
///    version).
/// 3. Per level, `distribute_quadtree` keeps about the level's budget (`features_per_level()`: a geometric
///    series of ratio 1/s, 217, 181, 151, 126, 105, 87, 73, 60 for 1000 features).
/// 4. Orientation: `detail::intensity_centroid_angle` on the unblurred level.
/// 5. Descriptors: rBRIEF, 256 tests, on the level blurred by a 7×7 Gaussian, σ = 2, reflect-101 border, the
///    test pattern rotated by the keypoint angle: `detail::orb_blur` (cv::GaussianBlur, as cv::ORB calls it) of
///    the box the level's keypoints sample, then `detail::rbrief_describe`, cv::ORB's `computeOrbDescriptors`
///    arithmetic (cos/sin in float, rounded offsets, I(p₁) < I(p₂)) with cv::ORB's learned 256-pair pattern
///    (`bit_pattern_31`, which ORB-SLAM3 itself copied from OpenCV). flowslam does not re-type that table: it
///    recovers it from cv::ORB::compute at run time (`detail::probe_orb_pattern`, once per process, checked
///    against cv::ORB's own descriptors) and, should that fail with some OpenCV build, describes each level
///    through cv::ORB::compute on *our* level image with octave-0 keypoints at level coordinates (the previous
///    implementation; tests/features checks that both paths give identical output). Either way this is
///    ORB-SLAM3's `computeDescriptors` on its blurred level (same blur and border, same pattern, same rounding
///    of the rotated offsets, all of which ORB-SLAM3 took from OpenCV), so the descriptors are compatible with
///    ORB-SLAM3's and with vocabularies trained on them, such as `ORBvoc.txt`. (Describing the full image
///    through cv::ORB with octaves set would make it rebuild its own pyramid, with INTER_LINEAR_EXACT and
///    `pow`-rounded scales, i.e. describe slightly different pixels than the ones we detected on.) Keypoints lie
///    ≥ 19 px inside their level and the rotated pattern reaches < 19 px, so every sample is inside the level.
/// 6. Positions are scaled to level 0 (x·s(l)); `size` = 31·s(l), `octave` = l, `response` = FAST score.
///
/// Keypoints come out level by level. The cell rows and the levels are processed with `cv::parallel_for_`
/// (OpenCV's thread pool; `cv::setNumThreads(1)` makes it sequential): each unit writes only its own slot, so
/// the output is bit-identical for any thread count. Deterministic: the same image gives the same keypoints
/// and descriptors. An extractor reuses its buffers and is not itself thread-safe: use one per thread.
class OrbExtractor {
 public:
  using Config = OrbExtractorConfig;

  /// ORB-SLAM3 `EDGE_THRESHOLD`.
  static constexpr int kEdgeThreshold = ImagePyramid::kEdgeThreshold;
  /// ORB-SLAM3 `PATCH_SIZE`.
  static constexpr int kPatchSize = detail::kOrbPatchSize;

  explicit OrbExtractor(const Config& cfg = Config{}) : OrbExtractor(cfg, detail::orb_pattern()) {}
  /// With the given rBRIEF pattern instead of the one recovered from cv::ORB (tests: an invalid pattern selects the
  /// cv::ORB::compute path). `pattern` must outlive the extractor.
  OrbExtractor(const Config& cfg, const detail::OrbPattern& pattern) : cfg_(cfg), pattern_(&pattern) {
    if (cfg.n_features < 0) throw Error("OrbExtractor: n_features must be >= 0, got " + std::to_string(cfg.n_features));
    if (cfg.n_levels < 1 || cfg.n_levels > 32) {
      throw Error("OrbExtractor: n_levels must be in [1, 32], got " + std::to_string(cfg.n_levels));
    }
    if (!(cfg.scale_factor > 1.0) || !std::isfinite(cfg.scale_factor)) {
      throw Error("OrbExtractor: scale_factor must be a finite number > 1, got " + std::to_string(cfg.scale_factor));
    }
    if (cfg.ini_th_fast < 1 || cfg.ini_th_fast > 255 || cfg.min_th_fast < 1 || cfg.min_th_fast > cfg.ini_th_fast) {
      throw Error("OrbExtractor: need 1 <= min_th_fast <= ini_th_fast <= 255, got ini_th_fast " +
                  std::to_string(cfg.ini_th_fast) + ", min_th_fast " + std::to_string(cfg.min_th_fast));
    }
    const auto n = static_cast<std::size_t>(cfg.n_levels);
    scale_.resize(n);
    inv_scale_.resize(n);
    sigma2_.resize(n);
    inv_sigma2_.resize(n);
    level_scale_f_.resize(n);
    for (std::size_t l = 0; l < n; ++l) {
      level_scale_f_[l] = pyramid_level_scale(cfg.scale_factor, static_cast<int>(l));
      scale_[l] = std::pow(cfg.scale_factor, static_cast<double>(l));
      inv_scale_[l] = 1.0 / scale_[l];
      sigma2_[l] = scale_[l] * scale_[l];  // ORB-SLAM3 mvLevelSigma2 = s(l)² (spec, Conventions)
      inv_sigma2_[l] = 1.0 / sigma2_[l];
    }
    features_per_level_ = level_budgets(cfg.n_features, cfg.scale_factor, cfg.n_levels);
    if (!pattern_->valid) {
      // Fallback (the pattern could not be recovered from this OpenCV): one cv::ORB per level (the levels are
      // described concurrently), of which only the descriptor path is used, on octave-0 keypoints: edge
      // threshold 19 (its border filter), patch 31 (the learned 256-pair pattern) and WTA_K = 2 (one bit per
      // pair) matter; the other arguments are placeholders.
      orbs_.resize(n);
      for (auto& o : orbs_) o = cv::ORB::create(500, 1.2f, 1, kEdgeThreshold, 0, 2, cv::ORB::HARRIS_SCORE, kPatchSize, 20);
    }
    levels_.resize(n);
  }
  /// Copies share nothing: a copy has the same configuration and fresh buffers (and an empty `pyramid()`).
  OrbExtractor(const OrbExtractor& o) : OrbExtractor(o.cfg_, *o.pattern_) {}
  OrbExtractor& operator=(const OrbExtractor& o) {
    if (this != &o) *this = OrbExtractor(o.cfg_, *o.pattern_);
    return *this;
  }
  OrbExtractor(OrbExtractor&&) noexcept = default;
  OrbExtractor& operator=(OrbExtractor&&) noexcept = default;
  ~OrbExtractor() = default;

  /// Detects and describes the ORB features of `gray` (CV_8UC1). Throws flowslam::Error on any other image.
  [[nodiscard]] Features extract(const cv::Mat& gray) {
    if (gray.empty() || gray.type() != CV_8UC1) {
      throw Error("OrbExtractor::extract: expected a non-empty 8-bit single-channel (CV_8UC1) image, got " +
                  std::to_string(gray.cols) + "x" + std::to_string(gray.rows) + " of type " +
                  std::to_string(gray.type()));
    }
    pyramid_.build(gray, cfg_.n_levels, cfg_.scale_factor);
    const int n_levels = pyramid_.n_levels();

    // Stage 1: FAST in every cell, one work unit per (level, cell row).
    units_.clear();
    for (int l = 0; l < n_levels; ++l) {
      LevelWork& lw = levels_[static_cast<std::size_t>(l)];
      lw.grid = FastCellGrid::make(pyramid_.level(l).size());
      lw.first_unit = units_.size();
      if (lw.grid.valid && features_per_level_[static_cast<std::size_t>(l)] > 0) {
        for (int i = 0; i < lw.grid.n_rows; ++i) units_.push_back({l, i});
      }
      lw.end_unit = units_.size();
    }
    unit_corners_.resize(units_.size());
    unit_scratch_.resize(units_.size());
    cv::parallel_for_(cv::Range(0, static_cast<int>(units_.size())), [this](const cv::Range& r) {
      for (int u = r.start; u < r.end; ++u) {
        const auto k = static_cast<std::size_t>(u);
        const Unit& unit = units_[k];
        unit_corners_[k].clear();
        detect_fast_cells_row(pyramid_.level(unit.level), levels_[static_cast<std::size_t>(unit.level)].grid, unit.row,
                              cfg_.ini_th_fast, cfg_.min_th_fast, unit_scratch_[k], unit_corners_[k]);
      }
    });

    // Stage 2: per level, quadtree, orientation, descriptors.
    cv::parallel_for_(cv::Range(0, n_levels), [this](const cv::Range& r) {
      for (int l = r.start; l < r.end; ++l) finish_level(l);
    });

    Features out;
    std::size_t total = 0;
    for (int l = 0; l < n_levels; ++l) total += levels_[static_cast<std::size_t>(l)].keypoints.size();
    out.keypoints.reserve(total);
    out.descriptors.reserve(total);
    for (int l = 0; l < n_levels; ++l) {
      const LevelWork& lw = levels_[static_cast<std::size_t>(l)];
      out.keypoints.insert(out.keypoints.end(), lw.keypoints.begin(), lw.keypoints.end());
      out.descriptors.insert(out.descriptors.end(), lw.descriptors.begin(), lw.descriptors.end());
    }
    return out;
  }

  [[nodiscard]] const Config& config() const noexcept { return cfg_; }
  [[nodiscard]] int n_levels() const noexcept { return cfg_.n_levels; }
  /// s(l) = scale_factor^l (ORB-SLAM3 `mvScaleFactor`).
  [[nodiscard]] double scale_factor(int level) const { return scale_.at(static_cast<std::size_t>(level)); }
  /// 1 / s(l) (ORB-SLAM3 `mvInvScaleFactor`).
  [[nodiscard]] double inv_scale_factor(int level) const { return inv_scale_.at(static_cast<std::size_t>(level)); }
  /// σ²(l) = s(l)² (ORB-SLAM3 `mvLevelSigma2`): the information of a level-l observation is I₂ / σ²(l).
  [[nodiscard]] double sigma2(int level) const { return sigma2_.at(static_cast<std::size_t>(level)); }
  /// 1 / σ²(l) = 1/1.44^l (ORB-SLAM3 `mvInvLevelSigma2`).
  [[nodiscard]] double inv_sigma2(int level) const { return inv_sigma2_.at(static_cast<std::size_t>(level)); }
  [[nodiscard]] const std::vector<double>& scale_factors() const noexcept { return scale_; }
  [[nodiscard]] const std::vector<double>& inv_scale_factors() const noexcept { return inv_scale_; }
  [[nodiscard]] const std::vector<double>& level_sigma2() const noexcept { return sigma2_; }
  [[nodiscard]] const std::vector<double>& inv_level_sigma2() const noexcept { return inv_sigma2_; }
  /// The per-level feature budgets (ORB-SLAM3 `mnFeaturesPerLevel`); they sum to n_features.
  [[nodiscard]] const std::vector<int>& features_per_level() const noexcept { return features_per_level_; }
  /// The pyramid of the last extracted image (views that the next `extract` overwrites).
  [[nodiscard]] const ImagePyramid& pyramid() const noexcept { return pyramid_; }

  /// ORB-SLAM3's per-level budgets: level 0 gets N·(1 − 1/s)/(1 − (1/s)^L), each next level the previous
  /// (unrounded) value / s, every level rounded, and the last level whatever remains, floored at 0 (spec §2.1).
  /// Computed in float as ORB-SLAM3 does, so that rounding ties fall the same way. (For a budget of a few
  /// features the rounded levels can exceed N; realistic budgets sum to N exactly.)
  [[nodiscard]] static std::vector<int> level_budgets(int n_features, double scale_factor, int n_levels) {
    std::vector<int> budget(static_cast<std::size_t>(std::max(n_levels, 0)), 0);
    if (n_levels <= 0) return budget;
    const float factor = 1.0f / static_cast<float>(scale_factor);
    float per_scale = static_cast<float>(n_features) * (1.0f - factor) /
                      (1.0f - static_cast<float>(std::pow(static_cast<double>(factor), static_cast<double>(n_levels))));
    int sum = 0;
    for (int l = 0; l + 1 < n_levels; ++l) {
      budget[static_cast<std::size_t>(l)] = cvRound(per_scale);
      sum += budget[static_cast<std::size_t>(l)];
      per_scale *= factor;
    }
    budget.back() = std::max(n_features - sum, 0);
    return budget;
  }

 private:
  struct Unit {
    int level = 0, row = 0;
  };
  struct LevelWork {
    FastCellGrid grid;
    std::size_t first_unit = 0, end_unit = 0;
    std::vector<cv::KeyPoint> candidates, cv_keypoints;
    QuadtreeScratch quadtree;
    std::vector<std::size_t> kept;
    std::vector<Keypoint> keypoints;
    std::vector<Descriptor> descriptors;
    cv::Mat blur_buffer, cv_descriptors;
  };

  /// Quadtree, orientation and descriptors of level `l`.
  void finish_level(int l) {
    LevelWork& lw = levels_[static_cast<std::size_t>(l)];
    lw.candidates.clear();
    lw.keypoints.clear();
    lw.descriptors.clear();
    for (std::size_t u = lw.first_unit; u < lw.end_unit; ++u) {
      lw.candidates.insert(lw.candidates.end(), unit_corners_[u].begin(), unit_corners_[u].end());
    }
    if (lw.candidates.empty()) return;
    distribute_quadtree(lw.candidates, lw.grid.width, lw.grid.height, features_per_level_[static_cast<std::size_t>(l)],
                        lw.quadtree, lw.kept);
    const cv::Mat& img = pyramid_.level(l);
    const float s = level_scale_f_[static_cast<std::size_t>(l)];
    // Orientation at level pixels; the keypoints keep their level position until they are described.
    int x_min = img.cols, x_max = -1, y_min = img.rows, y_max = -1;
    for (const std::size_t k : lw.kept) {
      const cv::KeyPoint& c = lw.candidates[k];
      const int x = cvRound(c.pt.x) + lw.grid.min_border;  // level pixels
      const int y = cvRound(c.pt.y) + lw.grid.min_border;
      Keypoint kp;
      kp.pt = Vec2f(static_cast<float>(x), static_cast<float>(y));
      kp.angle = detail::intensity_centroid_angle(img, x, y);
      kp.response = c.response;
      kp.size = static_cast<float>(kPatchSize) * s;
      kp.octave = l;
      lw.keypoints.push_back(kp);
      x_min = std::min(x_min, x), x_max = std::max(x_max, x), y_min = std::min(y_min, y), y_max = std::max(y_max, y);
    }
    lw.descriptors.resize(lw.keypoints.size());
    if (pattern_->valid) {
      // rBRIEF on this level (see the class comment): the blur of the keypoints' bounding box widened by the
      // pattern's reach (the blurred values there equal those of the whole blurred level), sampled per keypoint.
      const int reach = static_cast<int>(std::ceil(pattern_->radius)) + 1;
      const cv::Rect box = cv::Rect(x_min - reach, y_min - reach, x_max - x_min + 2 * reach + 1, y_max - y_min + 2 * reach + 1) &
                           cv::Rect(0, 0, img.cols, img.rows);
      // Into a view of a level-sized buffer, so that boxes of other sizes reuse it.
      lw.blur_buffer.create(img.size(), CV_8UC1);
      cv::Mat blurred = lw.blur_buffer(cv::Rect(0, 0, box.width, box.height));
      detail::orb_blur(img, box, blurred);
      const auto step = static_cast<std::ptrdiff_t>(blurred.step1());
      for (std::size_t i = 0; i < lw.keypoints.size(); ++i) {
        const Keypoint& kp = lw.keypoints[i];
        const std::uint8_t* center = blurred.ptr<std::uint8_t>(static_cast<int>(kp.pt.y()) - box.y) +
                                     (static_cast<int>(kp.pt.x()) - box.x);
        detail::rbrief_describe(center, step, kp.angle, *pattern_, lw.descriptors[i].bytes.data());
      }
    } else {
      // Fallback: cv::ORB on our level image, octave-0 keypoints at level coordinates.
      lw.cv_keypoints.clear();
      for (const Keypoint& kp : lw.keypoints) {
        lw.cv_keypoints.emplace_back(cv::Point2f(kp.pt.x(), kp.pt.y()), static_cast<float>(kPatchSize), kp.angle, kp.response, 0);
      }
      orbs_[static_cast<std::size_t>(l)]->compute(img, lw.cv_keypoints, lw.cv_descriptors);
      FLOWSLAM_ASSERT(lw.cv_keypoints.size() == lw.keypoints.size() && lw.cv_descriptors.rows == static_cast<int>(lw.keypoints.size()),
                      "cv::ORB::compute dropped keypoints: they must lie >= 19 px inside their level");
      for (std::size_t i = 0; i < lw.keypoints.size(); ++i) {
        std::memcpy(lw.descriptors[i].bytes.data(), lw.cv_descriptors.ptr(static_cast<int>(i)), kDescriptorBytes);
      }
    }
    // Positions to level 0 (x·s(l)).
    for (Keypoint& kp : lw.keypoints) kp.pt = Vec2f(kp.pt.x() * s, kp.pt.y() * s);
  }

  Config cfg_;
  const detail::OrbPattern* pattern_ = nullptr;  // never null
  std::vector<double> scale_, inv_scale_, sigma2_, inv_sigma2_;
  std::vector<float> level_scale_f_;  // s(l) in float: ORB-SLAM3's level-0 <-> level coordinate maps
  std::vector<int> features_per_level_;
  std::vector<cv::Ptr<cv::ORB>> orbs_;  // only with an invalid pattern
  // Per-frame buffers, reused.
  ImagePyramid pyramid_;
  std::vector<Unit> units_;
  std::vector<std::vector<cv::KeyPoint>> unit_corners_;
  std::vector<FastRowScratch> unit_scratch_;
  std::vector<LevelWork> levels_;
};

static_assert(FeatureExtractor<OrbExtractor>);

FLOWSLAM_END_NAMESPACE

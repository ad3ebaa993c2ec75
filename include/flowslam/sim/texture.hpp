// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: procedural tileable textures (gradient-noise fBm, cellular, bricks, tiles, wood,
// foliage, nearly blank), optional image textures, and mip-mapped trilinear sampling.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// The procedural texture families. Each is tileable (periodic in both axes) so that it can be
/// repeated over arbitrarily large surfaces without seams.
enum class TextureKind {
  noise,       ///< multi-octave gradient noise (plaster, generic natural surfaces)
  stone,       ///< cellular cobbles / flagstones with fBm detail
  bricks,      ///< running-bond bricks with mortar, per-brick albedo
  tiles,       ///< square tiles with grout, slight per-tile variation
  wood,        ///< planks with ring pattern and stretched grain
  foliage,     ///< dense leaf-like cells, repeated (repetitive texture)
  grass,       ///< fine high-frequency noise over low-frequency patches
  concrete,    ///< low-contrast fBm with speckles
  blank,       ///< nearly uniform (a few gray levels of low-frequency variation)
  clouds,      ///< soft low-frequency sky
  repetitive,  ///< identical tiles with a small motif, period 32 texels (aliasing trap for matching)
};

[[nodiscard]] inline std::string_view to_string(TextureKind k) {
  constexpr std::array<std::string_view, 11> names = {"noise",    "stone", "bricks", "tiles",
                                                      "wood",     "foliage", "grass",  "concrete",
                                                      "blank",    "clouds", "repetitive"};
  return names[static_cast<std::size_t>(k)];
}

namespace detail {

inline float fade5(float t) noexcept { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); }

/// Adds `amplitude` × periodic gradient noise (Perlin 2002 quintic fade) with `px`×`py` lattice
/// cells across the image to `out` (CV_32F). Gradients come from a precomputed hashed table.
inline void add_gradient_noise(cv::Mat& out, int px, int py, float amplitude, std::uint64_t seed) {
  std::vector<float> gx(static_cast<std::size_t>(px) * py), gy(gx.size());
  for (int j = 0; j < py; ++j)
    for (int i = 0; i < px; ++i) {
      const float a = 6.2831853f * hash_unit_float(hash_coords(seed, static_cast<std::uint64_t>(i),
                                                                static_cast<std::uint64_t>(j)));
      gx[static_cast<std::size_t>(j) * px + i] = std::cos(a);
      gy[static_cast<std::size_t>(j) * px + i] = std::sin(a);
    }
  const float sx = static_cast<float>(px) / static_cast<float>(out.cols);
  const float sy = static_cast<float>(py) / static_cast<float>(out.rows);
  for (int r = 0; r < out.rows; ++r) {
    float* row = out.ptr<float>(r);
    const float y = (static_cast<float>(r) + 0.5f) * sy;
    const int y0 = static_cast<int>(y);
    const float fy = y - static_cast<float>(y0);
    const int j0 = y0 % py, j1 = (y0 + 1) % py;
    const float wy = fade5(fy);
    for (int c = 0; c < out.cols; ++c) {
      const float x = (static_cast<float>(c) + 0.5f) * sx;
      const int x0 = static_cast<int>(x);
      const float fx = x - static_cast<float>(x0);
      const int i0 = x0 % px, i1 = (x0 + 1) % px;
      auto dotg = [&](int i, int j, float dx, float dy) {
        const std::size_t k = static_cast<std::size_t>(j) * px + i;
        return gx[k] * dx + gy[k] * dy;
      };
      const float n00 = dotg(i0, j0, fx, fy), n10 = dotg(i1, j0, fx - 1.0f, fy);
      const float n01 = dotg(i0, j1, fx, fy - 1.0f), n11 = dotg(i1, j1, fx - 1.0f, fy - 1.0f);
      const float wx = fade5(fx);
      const float a = n00 + wx * (n10 - n00), b = n01 + wx * (n11 - n01);
      row[c] += amplitude * (a + wy * (b - a));
    }
  }
}

/// Fractional Brownian motion: `octaves` gradient-noise octaves, lattice doubling each octave
/// starting at `base_x`×`base_y` cells, amplitude × `persistence` per octave; normalised to zero mean
/// and unit standard deviation.
inline cv::Mat fbm(int w, int h, int base_x, int base_y, int octaves, float persistence, std::uint64_t seed) {
  cv::Mat out(h, w, CV_32F, cv::Scalar(0));
  float amp = 1.0f;
  for (int o = 0; o < octaves; ++o) {
    const int px = base_x << o, py = base_y << o;
    if (px > w || py > h) break;
    add_gradient_noise(out, px, py, amp, hash_coords(seed, 0x6E6F697365ULL, static_cast<std::uint64_t>(o)));
    amp *= persistence;
  }
  cv::Scalar mean, stddev;
  cv::meanStdDev(out, mean, stddev);
  out = (out - mean[0]) / std::max(1e-6, stddev[0]);
  return out;
}

/// Periodic Worley (cellular) noise on a `gx`×`gy` grid: F1, F2 distances (in cell units) and the id of
/// the nearest feature point (Worley 1996).
struct Cellular {
  cv::Mat f1, f2;      // CV_32F
  cv::Mat cell_value;  // CV_32F, hashed per nearest cell, in [0,1)
};
inline Cellular cellular(int size, int gx, int gy, std::uint64_t seed) {
  Cellular c{cv::Mat(size, size, CV_32F), cv::Mat(size, size, CV_32F), cv::Mat(size, size, CV_32F)};
  auto feature = [&](int i, int j, float& fx, float& fy, float& val) {
    const int ii = ((i % gx) + gx) % gx, jj = ((j % gy) + gy) % gy;
    const std::uint64_t h = hash_coords(seed, static_cast<std::uint64_t>(ii), static_cast<std::uint64_t>(jj));
    fx = static_cast<float>(i) + 0.1f + 0.8f * hash_unit_float(h);
    fy = static_cast<float>(j) + 0.1f + 0.8f * hash_unit_float(mix64(h));
    val = hash_unit_float(mix64(h ^ 0x55ULL));
  };
  for (int r = 0; r < size; ++r)
    for (int col = 0; col < size; ++col) {
      const float x = (static_cast<float>(col) + 0.5f) * static_cast<float>(gx) / static_cast<float>(size);
      const float y = (static_cast<float>(r) + 0.5f) * static_cast<float>(gy) / static_cast<float>(size);
      const int ci = static_cast<int>(x), cj = static_cast<int>(y);
      float d1 = 1e9f, d2 = 1e9f, v1 = 0.0f;
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          float fx, fy, val;
          feature(ci + di, cj + dj, fx, fy, val);
          const float d = std::sqrt((fx - x) * (fx - x) + (fy - y) * (fy - y));
          if (d < d1) {
            d2 = d1;
            d1 = d;
            v1 = val;
          } else if (d < d2) {
            d2 = d;
          }
        }
      c.f1.at<float>(r, col) = d1;
      c.f2.at<float>(r, col) = d2;
      c.cell_value.at<float>(r, col) = v1;
    }
  return c;
}

inline float smoothstep(float e0, float e1, float x) noexcept {
  const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

}  // namespace detail

/// Generates a `size`×`size` tileable albedo texture in [0, 1] (CV_32F); `size` must be a power of two
/// ≥ 64. Deterministic in (kind, size, seed).
[[nodiscard]] inline cv::Mat make_texture(TextureKind kind, int size, std::uint64_t seed) {
  FLOWSLAM_ASSERT(size >= 64 && (size & (size - 1)) == 0, "texture size must be a power of two >= 64");
  using detail::fbm;
  Rng rng(hash_coords(seed, static_cast<std::uint64_t>(kind), 0x7465787475726531ULL));
  const std::uint64_t s1 = rng.next(), s2 = rng.next(), s3 = rng.next();
  cv::Mat t(size, size, CV_32F);
  const float base = static_cast<float>(rng.uniform(0.35, 0.65));
  switch (kind) {
    case TextureKind::noise: {
      t = base + 0.16f * fbm(size, size, 4, 4, 8, 0.6f, s1);
      break;
    }
    case TextureKind::concrete: {
      cv::Mat speck = fbm(size, size, size / 4, size / 4, 2, 0.5f, s2);
      t = base + 0.07f * fbm(size, size, 4, 4, 7, 0.55f, s1) + 0.05f * speck;
      break;
    }
    case TextureKind::grass: {
      t = base + 0.10f * fbm(size, size, 2, 2, 4, 0.5f, s1) + 0.12f * fbm(size, size, size / 16, size / 16, 3, 0.7f, s2);
      break;
    }
    case TextureKind::clouds: {
      t = 0.78f + 0.08f * fbm(size, size, 2, 2, 5, 0.55f, s1);
      break;
    }
    case TextureKind::blank: {
      // About ±1 % albedo: 1–3 gray levels under normal exposure (a "nearly blank" wall).
      t = base + 0.012f * fbm(size, size, 2, 2, 3, 0.5f, s1);
      break;
    }
    case TextureKind::stone: {
      const int cells = 8;
      auto cell = detail::cellular(size, cells, cells, s1);
      cv::Mat detail_noise = fbm(size, size, 8, 8, 6, 0.6f, s2);
      for (int r = 0; r < size; ++r)
        for (int c = 0; c < size; ++c) {
          const float edge = detail::smoothstep(0.0f, 0.12f, cell.f2.at<float>(r, c) - cell.f1.at<float>(r, c));
          const float v = base - 0.12f + 0.25f * cell.cell_value.at<float>(r, c) + 0.06f * detail_noise.at<float>(r, c);
          t.at<float>(r, c) = 0.12f + (v - 0.12f) * edge;
        }
      break;
    }
    case TextureKind::foliage:
    case TextureKind::repetitive: {
      // Foliage: a 128-texel motif of leaf-like cells tiled size/128 times (repetitive by design).
      // Repetitive: a 32-texel motif (bright dot on a dark cross) tiled, nearly identical copies.
      const int motif = kind == TextureKind::foliage ? std::min(size, 128) : 32;
      cv::Mat m(motif, motif, CV_32F);
      if (kind == TextureKind::foliage) {
        auto cell = detail::cellular(motif, 10, 10, s1);
        cv::Mat n = fbm(motif, motif, 4, 4, 4, 0.6f, s2);
        for (int r = 0; r < motif; ++r)
          for (int c = 0; c < motif; ++c) {
            const float f1 = cell.f1.at<float>(r, c), f2 = cell.f2.at<float>(r, c);
            const float leaf = 1.0f - detail::smoothstep(0.25f, 0.55f, f1);
            const float vein = detail::smoothstep(0.0f, 0.08f, f2 - f1);
            const float v = 0.08f + leaf * vein * (0.35f + 0.5f * cell.cell_value.at<float>(r, c)) + 0.04f * n.at<float>(r, c);
            m.at<float>(r, c) = v;
          }
      } else {
        for (int r = 0; r < motif; ++r)
          for (int c = 0; c < motif; ++c) {
            const float dx = static_cast<float>(c) - 15.5f, dy = static_cast<float>(r) - 15.5f;
            const float dot = 1.0f - detail::smoothstep(3.0f, 6.0f, std::sqrt(dx * dx + dy * dy));
            const float cross = (std::abs(dx) < 2.0f || std::abs(dy) < 2.0f) ? 0.15f : 0.0f;
            m.at<float>(r, c) = 0.3f + 0.45f * dot - cross;
          }
      }
      cv::repeat(m, size / motif, size / motif, t);
      if (kind == TextureKind::repetitive) t += 0.01f * fbm(size, size, 4, 4, 3, 0.5f, s3);
      break;
    }
    case TextureKind::bricks: {
      const int bw = size / 8, bh = size / 16, mortar = std::max(2, size / 128);
      cv::Mat n = fbm(size, size, 16, 16, 5, 0.6f, s2);
      const float mortar_albedo = static_cast<float>(rng.uniform(0.6, 0.8));
      for (int r = 0; r < size; ++r) {
        const int row = r / bh;
        const int offset = (row % 2) * (bw / 2);
        for (int c = 0; c < size; ++c) {
          const int cc = (c + offset) % size;
          const int col = cc / bw;
          const bool in_mortar = (r % bh) < mortar || (cc % bw) < mortar;
          const float brick = base + 0.25f * (hash_unit_float(hash_coords(s1, static_cast<std::uint64_t>(row),
                                                                          static_cast<std::uint64_t>(col))) - 0.5f);
          t.at<float>(r, c) = (in_mortar ? mortar_albedo : brick) + 0.05f * n.at<float>(r, c);
        }
      }
      break;
    }
    case TextureKind::tiles: {
      const int tw = size / 8, grout = std::max(2, size / 170);
      cv::Mat n = fbm(size, size, 8, 8, 5, 0.5f, s2);
      for (int r = 0; r < size; ++r)
        for (int c = 0; c < size; ++c) {
          const bool g = (r % tw) < grout || (c % tw) < grout;
          const float tile = base + 0.10f * (hash_unit_float(hash_coords(s1, static_cast<std::uint64_t>(r / tw),
                                                                         static_cast<std::uint64_t>(c / tw))) - 0.5f);
          t.at<float>(r, c) = (g ? 0.2f : tile) + 0.03f * n.at<float>(r, c);
        }
      break;
    }
    case TextureKind::wood: {
      const int planks = 8, pw = size / planks;
      cv::Mat warp = fbm(size, size, 2, 8, 4, 0.5f, s1);
      cv::Mat grain = fbm(size, size, 4, 64, 3, 0.6f, s2);
      for (int r = 0; r < size; ++r)
        for (int c = 0; c < size; ++c) {
          const int p = r / pw;
          const float ph = hash_unit_float(hash_coords(s3, static_cast<std::uint64_t>(p)));
          const float y = static_cast<float>(r % pw) / static_cast<float>(pw);
          const float ring = std::sin(6.2831853f * (3.0f * y + 0.8f * warp.at<float>(r, c) + ph * 4.0f));
          const bool seam = (r % pw) < 2;
          const float v = base + 0.1f * (ph - 0.5f) + 0.07f * ring + 0.04f * grain.at<float>(r, c);
          t.at<float>(r, c) = seam ? 0.15f : v;
        }
      break;
    }
  }
  cv::min(cv::max(t, 0.0f), 1.0f, t);
  return t;
}

/// A grayscale image texture from a file: converted to [0,1] float and resized to `size`×`size`
/// (a power of two); wraps like the procedural ones (seams may show).
[[nodiscard]] inline cv::Mat load_texture(const std::filesystem::path& path, int size) {
  cv::Mat img = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
  if (img.empty()) throw Error("load_texture: cannot read image " + path.string());
  cv::Mat f;
  img.convertTo(f, CV_32F, 1.0 / 255.0);
  cv::resize(f, f, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  return f;
}

/// Every readable image (png, jpg, jpeg, bmp, tif) in a folder and its subfolders, sorted by path, as textures.
[[nodiscard]] inline std::vector<cv::Mat> load_texture_folder(const std::filesystem::path& dir, int size) {
  if (!std::filesystem::is_directory(dir)) throw Error("load_texture_folder: not a folder: " + dir.string());
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff")
      files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<cv::Mat> out;
  for (const auto& p : files) out.push_back(load_texture(p, size));
  if (out.empty()) throw Error("load_texture_folder: no image in " + dir.string());
  return out;
}

/// A square power-of-two texture with its full mip chain (2×2 box filter), sampled with wrap-around
/// addressing and trilinear filtering (bilinear in the two nearest levels).
class MipTexture {
 public:
  MipTexture() = default;
  explicit MipTexture(const cv::Mat& albedo) {
    FLOWSLAM_ASSERT(albedo.type() == CV_32F && albedo.rows == albedo.cols && (albedo.rows & (albedo.rows - 1)) == 0,
                    "MipTexture needs a square power-of-two CV_32F image");
    size_ = albedo.rows;
    cv::Mat level = albedo.clone();
    while (true) {
      levels_.push_back(level);
      if (level.rows == 1) break;
      cv::Mat next(level.rows / 2, level.cols / 2, CV_32F);
      for (int r = 0; r < next.rows; ++r)
        for (int c = 0; c < next.cols; ++c)
          next.at<float>(r, c) = 0.25f * (level.at<float>(2 * r, 2 * c) + level.at<float>(2 * r, 2 * c + 1) +
                                          level.at<float>(2 * r + 1, 2 * c) + level.at<float>(2 * r + 1, 2 * c + 1));
      level = next;
    }
    for (std::size_t l = 0; l < levels_.size(); ++l) {
      data_.push_back(levels_[l].ptr<float>(0));
      sizes_.push_back(levels_[l].cols);
      scales_.push_back(1.0f / static_cast<float>(1 << l));
    }
  }
  MipTexture(const MipTexture& o) : size_(o.size_), levels_(o.levels_), sizes_(o.sizes_), scales_(o.scales_) { rebind(); }
  MipTexture& operator=(const MipTexture& o) {
    size_ = o.size_;
    levels_ = o.levels_;
    sizes_ = o.sizes_;
    scales_ = o.scales_;
    rebind();
    return *this;
  }
  MipTexture(MipTexture&&) noexcept = default;
  MipTexture& operator=(MipTexture&&) noexcept = default;

  [[nodiscard]] int size() const noexcept { return size_; }
  [[nodiscard]] int num_levels() const noexcept { return static_cast<int>(levels_.size()); }
  [[nodiscard]] const cv::Mat& level(int l) const { return levels_[static_cast<std::size_t>(l)]; }

  /// Bilinear sample of level `l` at level-0 texel coordinates (s, t); texel centres at integers + 0.5.
  /// (Hand-written rather than cv::remap: one sample per call, wrap addressing, no allocation.)
  [[nodiscard]] float bilinear(int l, float s, float t) const noexcept {
    const auto lu = static_cast<std::size_t>(l);
    const float* m = data_[lu];
    const int n = sizes_[lu];
    const float scale = scales_[lu];
    const float x = s * scale - 0.5f, y = t * scale - 0.5f;
    const int xi = fast_floor(x), yi = fast_floor(y);
    const int mask = n - 1;
    const int x0 = xi & mask, y0 = yi & mask;
    const int x1 = (x0 + 1) & mask, y1 = (y0 + 1) & mask;
    const float ax = x - static_cast<float>(xi), ay = y - static_cast<float>(yi);
    const float* r0 = m + static_cast<std::ptrdiff_t>(y0) * n;
    const float* r1 = m + static_cast<std::ptrdiff_t>(y1) * n;
    const float a = r0[x0] + ax * (r0[x1] - r0[x0]);
    const float b = r1[x0] + ax * (r1[x1] - r1[x0]);
    return a + ay * (b - a);
  }

  /// floor() for |x| < 2³¹ without a libm call (x86-64 baseline has no SSE4.1 roundss).
  [[nodiscard]] static int fast_floor(float x) noexcept {
    const int i = static_cast<int>(x);
    return i - (x < static_cast<float>(i) ? 1 : 0);
  }

  /// Trilinear sample: `lod` = log2(texels per pixel footprint), clamped to the chain.
  [[nodiscard]] float sample(float s, float t, float lod) const noexcept {
    const float max_lod = static_cast<float>(levels_.size() - 1);
    if (!(lod > 0.0f)) return bilinear(0, s, t);
    if (lod >= max_lod) return bilinear(static_cast<int>(max_lod), s, t);
    const int l0 = static_cast<int>(lod);
    const float w = lod - static_cast<float>(l0);
    const float a = bilinear(l0, s, t);
    return a + w * (bilinear(l0 + 1, s, t) - a);
  }

 private:
  void rebind() {
    data_.clear();
    for (const auto& m : levels_) data_.push_back(m.ptr<float>(0));
  }

  int size_ = 0;
  std::vector<cv::Mat> levels_;  // continuous CV_32F, shared (cv::Mat reference counting) between copies
  std::vector<const float*> data_;
  std::vector<int> sizes_;
  std::vector<float> scales_;
};

/// log2(x) for normal x > 0 from the float's exponent and a cubic fit of log2 on the mantissa [1, 2)
/// (|error| < 0.0014 level, enough for a mip level; avoids a libm call per pixel).
[[nodiscard]] inline float fast_log2(float x) noexcept {
  std::uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  const int e = static_cast<int>((bits >> 23) & 0xFF) - 127;
  bits = (bits & 0x007FFFFFu) | 0x3F800000u;
  float m;
  std::memcpy(&m, &bits, sizeof m);
  const float t = m - 1.0f;  // least-squares cubic for log2(1 + t) on [0, 1], |error| < 0.0014
  return static_cast<float>(e) + t * (1.4234853f + t * (-0.58773377f + t * 0.16555885f));
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE

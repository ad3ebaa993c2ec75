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

/// Intensity-centroid orientation (Rosin 1999; Rublee et al. 2011, §3.2) of the disc of radius 15 around pixel
/// (x, y) of `img`: θ = atan2(m01, m10) in degrees, [0, 360), with m_pq = Σ u^p v^q I(x+u, y+v) over the disc.
/// Uses cv::fastAtan2 (±0.3°) as ORB-SLAM3 and OpenCV's ORB do. Reads up to 15 px around (x, y).
[[nodiscard]] inline float intensity_centroid_angle(const cv::Mat& img, int x, int y) {
  const auto& ext = disc_row_extents();
  const std::uint8_t* c = img.ptr<std::uint8_t>(y) + x;
  const std::ptrdiff_t step = static_cast<std::ptrdiff_t>(img.step1());
  int m10 = 0, m01 = 0;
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
  return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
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
///    one cv::FAST call per cell row (see there; tests/features checks it against the literal version).
/// 3. Per level, `distribute_quadtree` keeps about the level's budget (`features_per_level()`: a geometric
///    series of ratio 1/s, 217, 181, 151, 126, 105, 87, 73, 60 for 1000 features).
/// 4. Orientation: `detail::intensity_centroid_angle` on the unblurred level.
/// 5. Descriptors: rBRIEF, 256 tests, on the level blurred by a 7×7 Gaussian, σ = 2, reflect-101 border, the
///    test pattern rotated by the keypoint angle. They are computed by `cv::ORB::compute` rather than by a
///    re-typed copy of the learned 256-pair pattern (`bit_pattern_31`, which ORB-SLAM3 itself copied from
///    OpenCV): for each level we hand cv::ORB *our* level image and the level's keypoints at level
///    coordinates with octave 0 and our angle. cv::ORB then builds a one-level "pyramid" that is that image
///    itself, pads it by reflect-101, blurs it with GaussianBlur 7×7 σ 2 and samples the rotated pattern at
///    the keypoints: the same computation as ORB-SLAM3's `computeDescriptors` on its blurred level (same blur
///    and border, same pattern, same rounding of the rotated offsets, all of which ORB-SLAM3 took from OpenCV).
///    (Passing the full image with octaves set instead would make cv::ORB rebuild its own pyramid, with
///    INTER_LINEAR_EXACT and `pow`-rounded scales, i.e. describe slightly different pixels than the ones we
///    detected on, and it would cost a second pyramid.) The descriptors are therefore compatible with
///    ORB-SLAM3's and with vocabularies trained on them, such as `ORBvoc.txt`. Keypoints lie ≥ 19 px inside their level, so cv::ORB's border
///    filter (edge threshold 19) never drops one; `extract` asserts it. tests/features checks the level
///    semantics against cv::ORB's own octave handling.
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

  explicit OrbExtractor(const Config& cfg = Config{}) : cfg_(cfg) {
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
    // One cv::ORB per level (the levels are described concurrently). Only its descriptor path is used, on
    // octave-0 keypoints: edge threshold 19 (its border filter), patch 31 (selects the learned 256-pair
    // rBRIEF pattern) and WTA_K = 2 (one bit per pair) matter; the other arguments are placeholders.
    orbs_.resize(n);
    for (auto& o : orbs_) o = cv::ORB::create(500, 1.2f, 1, kEdgeThreshold, 0, 2, cv::ORB::HARRIS_SCORE, kPatchSize, 20);
    levels_.resize(n);
  }
  /// Copies share nothing: a copy has the same configuration and fresh buffers (and an empty `pyramid()`).
  OrbExtractor(const OrbExtractor& o) : OrbExtractor(o.cfg_) {}
  OrbExtractor& operator=(const OrbExtractor& o) {
    if (this != &o) *this = OrbExtractor(o.cfg_);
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
    out.descriptors.resize(total);
    std::size_t k = 0;
    for (int l = 0; l < n_levels; ++l) {
      const LevelWork& lw = levels_[static_cast<std::size_t>(l)];
      for (std::size_t i = 0; i < lw.keypoints.size(); ++i, ++k) {
        out.keypoints.push_back(lw.keypoints[i]);
        std::memcpy(out.descriptors[k].bytes.data(), lw.descriptors.ptr(static_cast<int>(i)), kDescriptorBytes);
      }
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
    std::vector<Keypoint> keypoints;
    cv::Mat descriptors;
  };

  /// Quadtree, orientation and descriptors of level `l`.
  void finish_level(int l) {
    LevelWork& lw = levels_[static_cast<std::size_t>(l)];
    lw.candidates.clear();
    lw.keypoints.clear();
    lw.cv_keypoints.clear();
    for (std::size_t u = lw.first_unit; u < lw.end_unit; ++u) {
      lw.candidates.insert(lw.candidates.end(), unit_corners_[u].begin(), unit_corners_[u].end());
    }
    if (lw.candidates.empty()) {
      lw.descriptors.release();
      return;
    }
    const std::vector<std::size_t> kept = distribute_quadtree(lw.candidates, lw.grid.width, lw.grid.height,
                                                              features_per_level_[static_cast<std::size_t>(l)]);
    const cv::Mat& img = pyramid_.level(l);
    const float s = level_scale_f_[static_cast<std::size_t>(l)];
    for (const std::size_t k : kept) {
      const cv::KeyPoint& c = lw.candidates[k];
      const int x = cvRound(c.pt.x) + lw.grid.min_border;  // level pixels
      const int y = cvRound(c.pt.y) + lw.grid.min_border;
      const float angle = detail::intensity_centroid_angle(img, x, y);
      lw.cv_keypoints.emplace_back(cv::Point2f(static_cast<float>(x), static_cast<float>(y)),
                                   static_cast<float>(kPatchSize), angle, c.response, 0);
    }
    // rBRIEF on this level (see the class comment): our level image, octave-0 keypoints at level coordinates.
    orbs_[static_cast<std::size_t>(l)]->compute(img, lw.cv_keypoints, lw.descriptors);
    FLOWSLAM_ASSERT(lw.cv_keypoints.size() == kept.size() && lw.descriptors.rows == static_cast<int>(kept.size()),
                    "cv::ORB::compute dropped keypoints: they must lie >= 19 px inside their level");
    for (const auto& c : lw.cv_keypoints) {
      Keypoint kp;
      kp.pt = Vec2f(c.pt.x * s, c.pt.y * s);
      kp.angle = c.angle;
      kp.response = c.response;
      kp.size = static_cast<float>(kPatchSize) * s;
      kp.octave = l;
      lw.keypoints.push_back(kp);
    }
  }

  Config cfg_;
  std::vector<double> scale_, inv_scale_, sigma2_, inv_sigma2_;
  std::vector<float> level_scale_f_;  // s(l) in float: ORB-SLAM3's level-0 <-> level coordinate maps
  std::vector<int> features_per_level_;
  std::vector<cv::Ptr<cv::ORB>> orbs_;
  // Per-frame buffers, reused.
  ImagePyramid pyramid_;
  std::vector<Unit> units_;
  std::vector<std::vector<cv::KeyPoint>> unit_corners_;
  std::vector<FastRowScratch> unit_scratch_;
  std::vector<LevelWork> levels_;
};

static_assert(FeatureExtractor<OrbExtractor>);

FLOWSLAM_END_NAMESPACE

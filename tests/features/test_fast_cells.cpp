// SPDX-License-Identifier: BSD-3-Clause
// Tests: the FAST scores (scalar, SSE2, AVX2) and the per-row cell detection against ORB-SLAM3's literal per-cell cv::FAST.
#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/features/fast_cells.hpp"
#include "flowslam/features/pyramid.hpp"
#include "support/data.hpp"
#include "synthetic.hpp"

namespace {

std::vector<cv::Mat> test_images() {
  std::vector<cv::Mat> imgs = {flowslam::testing::textured_image(640, 480, 31),
                               flowslam::testing::textured_image(640, 480, 32, 0.25),
                               flowslam::testing::textured_image(752, 480, 33)};
  cv::Mat noise(480, 640, CV_8UC1);
  cv::RNG rng(34);
  rng.fill(noise, cv::RNG::NORMAL, 128, 12);  // dense corners with many equal scores (plateaus)
  imgs.push_back(noise);
  cv::Mat flat(480, 640, CV_8UC1, cv::Scalar::all(90));
  cv::circle(flat, cv::Point(300, 200), 40, cv::Scalar::all(140), cv::FILLED);  // a few corners only
  imgs.push_back(flat);
  const auto dir = flowslam::testing::data_dir("tartanair_hospital_P000_189");
  if (dir) {
    for (const char* f : {"000000_left.png", "000120_left.png"}) {
      const cv::Mat real = cv::imread((*dir / "image_left" / f).string(), cv::IMREAD_GRAYSCALE);
      if (!real.empty()) imgs.push_back(real);
    }
  }
  return imgs;
}

bool same(const std::vector<cv::KeyPoint>& a, const std::vector<cv::KeyPoint>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].pt != b[i].pt || a[i].response != b[i].response || a[i].size != b[i].size || a[i].angle != b[i].angle ||
        a[i].octave != b[i].octave || a[i].class_id != b[i].class_id) {
      return false;
    }
  }
  return true;
}

}  // namespace

TEST_CASE("fast_score equals cv::FAST's non-maximum-suppression response", "[features][fast]") {
  int checked = 0, wrong = 0;
  for (const cv::Mat& img : test_images()) {
    for (const int th : {7, 20, 40}) {
      std::vector<cv::KeyPoint> kps;
      cv::FAST(img, kps, th, true);
      const auto step = static_cast<std::ptrdiff_t>(img.step1());
      for (const auto& kp : kps) {
        const int s = flowslam::detail::fast_score(img.ptr<std::uint8_t>(cvRound(kp.pt.y)) + cvRound(kp.pt.x), step);
        ++checked;
        wrong += static_cast<float>(s) == kp.response ? 0 : 1;
      }
      // And the segment test: every cv::FAST corner (without suppression) scores at least the threshold.
      std::vector<cv::KeyPoint> all;
      cv::FAST(img, all, th, false);
      for (const auto& kp : all) {
        const int x = cvRound(kp.pt.x), y = cvRound(kp.pt.y);
        wrong += flowslam::detail::fast_score(img.ptr<std::uint8_t>(y) + x, step) >= th ? 0 : 1;
      }
    }
  }
  CHECK(checked > 10000);
  CHECK(wrong == 0);
}

TEST_CASE("the vectorised FAST score rows equal the scalar scores", "[features][fast]") {
  // fast_score_row (SSE2 blocks with the compass pre-test) against fast_score_row_scalar on every pixel of every
  // level, at several thresholds and row lengths (whole blocks, a partial last block, rows under 16 px).
  long pixels = 0, wrong = 0, corners = 0;
  for (const cv::Mat& img : test_images()) {
    flowslam::ImagePyramid pyr;
    pyr.build(img, 8, 1.2);
    for (int l = 0; l < pyr.n_levels(); l += 3) {
      const cv::Mat& lev = pyr.level(l);
      const auto step = static_cast<std::ptrdiff_t>(lev.step1());
      for (const int th : {1, 7, 20, 60}) {
        for (const int n : {lev.cols - 6, 16, 37, 9}) {
          std::vector<std::uint8_t> fast(static_cast<std::size_t>(n)), ref(static_cast<std::size_t>(n));
          for (int y = 3; y < lev.rows - 3; y += 2) {
            const std::uint8_t* p = lev.ptr<std::uint8_t>(y) + 3;
            flowslam::detail::fast_score_row(p, n, step, th, fast.data());
            flowslam::detail::fast_score_row_scalar(p, n, step, th, ref.data());
            pixels += n;
            for (int x = 0; x < n; ++x) {
              wrong += fast[static_cast<std::size_t>(x)] == ref[static_cast<std::size_t>(x)] ? 0 : 1;
              corners += ref[static_cast<std::size_t>(x)] > 0 ? 1 : 0;
            }
          }
        }
      }
    }
  }
  INFO(pixels << " pixels, " << corners << " corners");
  CHECK(corners > 100000);
  CHECK(wrong == 0);
}

#if defined(FLOWSLAM_FAST_AVX2)
TEST_CASE("the AVX2 first pass equals the SSE2 one", "[features][fast]") {
  if (!flowslam::detail::fast_avx2_available()) {
    WARN("no AVX2 on this CPU: only the SSE2 first pass runs here");
    return;
  }
  long rows = 0, wrong = 0, scored = 0;
  for (const cv::Mat& img : test_images()) {
    flowslam::ImagePyramid pyr;
    pyr.build(img, 8, 1.2);
    for (int l = 0; l < pyr.n_levels(); ++l) {
      const cv::Mat& lev = pyr.level(l);
      const flowslam::detail::FastCircleOffsets circle(static_cast<std::ptrdiff_t>(lev.step1()));
      for (const auto& [ini, min] : std::vector<std::pair<int, int>>{{20, 7}, {12, 12}, {40, 5}}) {
        for (const int w : {lev.cols - 6, 16, 47, 64}) {
          const int words = ((w + 15) / 16 + 63) / 64;
          for (int y = 3; y < lev.rows - 3; y += 3) {
            std::vector<std::uint8_t> a(static_cast<std::size_t>(w) + 16, 0xAB), b(static_cast<std::size_t>(w) + 16, 0xAB);
            std::vector<std::uint64_t> sa(static_cast<std::size_t>(words)), pa(sa), sb(sa), pb(sa);
            const std::uint8_t* src = lev.ptr<std::uint8_t>(y) + 3;
            const auto ti = flowslam::detail::fast_threshold_sse2(ini), tm = flowslam::detail::fast_threshold_sse2(min);
            flowslam::detail::fast_first_pass_row_sse2(src, a.data(), w, circle, ti, tm, min < ini, sa.data(), pa.data());
            flowslam::detail::fast_first_pass_row_avx2(src, b.data(), w, circle, ti, tm, min < ini, sb.data(), pb.data());
            ++rows;
            // Scored blocks hold the exact scores, the others 0, and the block states agree (the AVX2 pass scores
            // both blocks of a pair, so it may mark scored what SSE2 leaves pending or zero: never the reverse).
            for (int b16 = 0; b16 < (w + 15) / 16; ++b16) {
              const auto bit = std::uint64_t{1} << (b16 & 63);
              const bool s_a = (sa[static_cast<std::size_t>(b16 >> 6)] & bit) != 0U, s_b = (sb[static_cast<std::size_t>(b16 >> 6)] & bit) != 0U;
              const bool p_a = (pa[static_cast<std::size_t>(b16 >> 6)] & bit) != 0U, p_b = (pb[static_cast<std::size_t>(b16 >> 6)] & bit) != 0U;
              wrong += (s_a && !s_b) || (p_b && !p_a) || (p_b && s_b) ? 1 : 0;
              scored += s_b ? 1 : 0;
              for (int x = 16 * b16; x < std::min(w, 16 * b16 + 16); ++x) {
                if (s_a && s_b) wrong += a[static_cast<std::size_t>(x)] == b[static_cast<std::size_t>(x)] ? 0 : 1;
                if (!s_a && !s_b) wrong += a[static_cast<std::size_t>(x)] == 0 && b[static_cast<std::size_t>(x)] == 0 ? 0 : 1;
              }
            }
            wrong += a[static_cast<std::size_t>(w)] == 0xAB && b[static_cast<std::size_t>(w)] == 0xAB ? 0 : 1;  // nothing past w
          }
        }
      }
    }
  }
  INFO(rows << " rows, " << scored << " scored blocks");
  CHECK(scored > 10000);
  CHECK(wrong == 0);
}
#endif

TEST_CASE("one FAST score map per cell row equals ORB-SLAM3's per-cell cv::FAST", "[features][fast]") {
  const std::vector<std::pair<int, int>> thresholds = {{20, 7}, {12, 5}, {40, 10}, {20, 20}, {9, 12}};
  int rows = 0, mismatched_rows = 0;
  std::size_t corners = 0;
  flowslam::FastRowScratch scratch;
  std::vector<cv::Mat> imgs = test_images();
  // Small images: levels narrower than 16 + 38 px take the scalar path.
  for (const cv::Size sz : {cv::Size(60, 58), cv::Size(53, 70), cv::Size(100, 45)}) {
    imgs.push_back(flowslam::testing::textured_image(sz.width, sz.height, static_cast<unsigned>(sz.width)));
  }
  for (const cv::Mat& img : imgs) {
    flowslam::ImagePyramid pyr;
    pyr.build(img, 8, 1.2);
    for (int l = 0; l < pyr.n_levels(); ++l) {
      const auto g = flowslam::FastCellGrid::make(pyr.level(l).size());
      if (!g.valid) continue;
      for (const auto& [ini, min] : thresholds) {
        for (int i = 0; i < g.n_rows; ++i) {
          std::vector<cv::KeyPoint> ref, fast;
          flowslam::detect_fast_cells_row_reference(pyr.level(l), g, i, ini, min, ref);
          flowslam::detect_fast_cells_row(pyr.level(l), g, i, ini, min, scratch, fast);
          ++rows;
          corners += ref.size();
          mismatched_rows += same(ref, fast) ? 0 : 1;
        }
      }
    }
  }
  INFO(rows << " cell rows, " << corners << " corners");
  CHECK(corners > 50000);
  CHECK(mismatched_rows == 0);
}

TEST_CASE("FastCellGrid is ORB-SLAM3's layout and its interiors tile the detection area", "[features][fast]") {
  const auto g = flowslam::FastCellGrid::make({640, 480});
  CHECK(g.min_border == 16);
  CHECK(g.width == 608);
  CHECK(g.height == 448);
  CHECK(g.n_cols == 17);  // floor(608 / 35)
  CHECK(g.n_rows == 12);  // floor(448 / 35)
  CHECK(g.w_cell == 36);  // ceil(608 / 17)
  CHECK(g.h_cell == 38);  // ceil(448 / 12)
  // Interiors [x0 + 3, x1 − 3) tile [19, 621).
  int next = 19;
  for (int j = 0; j < g.n_cols; ++j) {
    int x0 = 0, x1 = 0;
    REQUIRE(g.col_window(j, x0, x1));
    CHECK(x0 + 3 == next);
    next = x1 - 3;
  }
  CHECK(next == 640 - 19);
  // Levels without room for a corner.
  CHECK_FALSE(flowslam::FastCellGrid::make({38, 100}).valid);
  const auto tiny = flowslam::FastCellGrid::make({60, 50});
  CHECK(tiny.valid);
  CHECK(tiny.n_cols == 1);
  CHECK(tiny.n_rows == 1);
}

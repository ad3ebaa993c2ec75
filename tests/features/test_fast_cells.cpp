// SPDX-License-Identifier: BSD-3-Clause
// Tests: the FAST score and the one-call-per-row cell detection against ORB-SLAM3's literal per-cell cv::FAST.
#include <algorithm>
#include <filesystem>
#include <string>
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
    if (a[i].pt != b[i].pt || a[i].response != b[i].response) return false;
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
      for (std::size_t i = 0; i < kps.size(); i += 16) {
        // The lane-parallel batch (up to 16 at once) and the scalar score, against cv::FAST.
        const std::uint8_t* ptrs[16];
        int batch[16];
        const int n = static_cast<int>(std::min<std::size_t>(16, kps.size() - i));
        for (int b = 0; b < n; ++b) {
          const auto& kp = kps[i + static_cast<std::size_t>(b)];
          ptrs[b] = img.ptr<std::uint8_t>(cvRound(kp.pt.y)) + cvRound(kp.pt.x);
        }
        flowslam::detail::fast_scores16(ptrs, n, step, batch);
        for (int b = 0; b < n; ++b) {
          const int s = flowslam::detail::fast_score(ptrs[b], step);
          ++checked;
          wrong += static_cast<float>(s) == kps[i + static_cast<std::size_t>(b)].response && batch[b] == s ? 0 : 1;
        }
      }
      // And the segment test: every cv::FAST corner (without suppression) scores at least the threshold.
      std::vector<cv::KeyPoint> all;
      cv::FAST(img, all, th, false);
      for (const auto& kp : all) {
        const int x = cvRound(kp.pt.x), y = cvRound(kp.pt.y);
        wrong += flowslam::detail::fast_score(img.ptr<std::uint8_t>(y) + x, static_cast<std::ptrdiff_t>(img.step1())) >= th ? 0 : 1;
      }
    }
  }
  CHECK(checked > 10000);
  CHECK(wrong == 0);
}

TEST_CASE("one cv::FAST call per cell row equals ORB-SLAM3's per-cell cv::FAST", "[features][fast]") {
  const std::vector<std::pair<int, int>> thresholds = {{20, 7}, {12, 5}, {40, 10}, {20, 20}};
  int rows = 0, mismatched_rows = 0;
  std::size_t corners = 0;
  flowslam::FastRowScratch scratch;
  for (const cv::Mat& img : test_images()) {
    flowslam::ImagePyramid pyr;
    pyr.build(img, 8, 1.2);
    for (int l = 0; l < pyr.n_levels(); ++l) {
      const auto g = flowslam::FastCellGrid::make(pyr.level(l).size());
      REQUIRE(g.valid);
      for (const auto& [ini, min] : thresholds) {
        for (int i = 0; i < g.n_rows; ++i) {
          std::vector<cv::KeyPoint> ref, fast, always_scored;
          flowslam::detect_fast_cells_row_reference(pyr.level(l), g, i, ini, min, ref);
          flowslam::detect_fast_cells_row(pyr.level(l), g, i, ini, min, scratch, fast);
          // Never handing dense rows to the literal way: the scored path on every row.
          flowslam::detect_fast_cells_row(pyr.level(l), g, i, ini, min, scratch, always_scored, 1e9);
          ++rows;
          corners += ref.size();
          mismatched_rows += same(ref, fast) && same(ref, always_scored) ? 0 : 1;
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

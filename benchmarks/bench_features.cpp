// SPDX-License-Identifier: BSD-3-Clause
// bench_features: flowslam's ORB-SLAM3 extractor against cv::ORB (1000 features, 8 levels, scale 1.2) on
// 640×480 images: time per image, keypoints per image, and repeatability under known homographies.
//
// Repeatability: a keypoint k of image I counts as re-detected when the same detector, run on I warped by a
// known homography H, has a keypoint k' with |H(k) − k'| < 2·s(octave(k')) px (2 px at the re-detection's
// pyramid level), over the keypoints whose H(k) lands inside the warped image. Two homographies (10° and
// −20° rotation with 1.3× and 1.5× zoom and a little perspective, both zooming in so that the warped image
// has no empty border), applied to every image of the set. Both detectors are measured in the same run, on
// the same images. Benchmarks named .../threads:1 run OpenCV (and so both extractors) single-threaded;
// .../threads:0 use OpenCV's default thread count (flowslam's extractor spreads cell rows and levels over it,
// cv::ORB parallelises inside some of its OpenCV calls).
//
// Data: the real TartanAir hospital frames ($FLOWSLAM_DATA or ../shared/data,
// tartanair_hospital_P000_189/image_left/*.png; the benchmarks report an error naming the folder when it is
// absent) and synthetic textured images (tests/features/synthetic.hpp).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "../tests/features/synthetic.hpp"
#include "flowslam/features/orb_extractor.hpp"

namespace {

namespace fs = std::filesystem;

constexpr int kFeatures = 1000;
constexpr int kLevels = 8;
constexpr float kScale = 1.2f;

struct Detected {
  std::vector<cv::Point2f> pts;
  std::vector<int> octaves;
};

enum class Detector { flowslam, cv_orb };
enum class Source { tartanair, synthetic };

fs::path data_root() {
  if (const char* env = std::getenv("FLOWSLAM_DATA"); env != nullptr && *env != '\0') return env;
  return FLOWSLAM_DEFAULT_DATA_DIR;
}

fs::path tartanair_dir() { return data_root() / "tartanair_hospital_P000_189" / "image_left"; }

/// Every 4th real frame (48 of 189), grey, 640×480; empty when the folder is absent.
const std::vector<cv::Mat>& real_images() {
  static const std::vector<cv::Mat> imgs = [] {
    std::vector<cv::Mat> out;
    const fs::path dir = tartanair_dir();
    if (!fs::is_directory(dir)) return out;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().extension() == ".png") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (std::size_t i = 0; i < files.size(); i += 4) {
      cv::Mat g = cv::imread(files[i].string(), cv::IMREAD_GRAYSCALE);
      if (!g.empty()) out.push_back(g);
    }
    return out;
  }();
  return imgs;
}

const std::vector<cv::Mat>& synthetic_images() {
  static const std::vector<cv::Mat> imgs = [] {
    std::vector<cv::Mat> out;
    for (unsigned seed = 101; seed < 109; ++seed) {
      out.push_back(flowslam::testing::textured_image(640, 480, seed, seed % 2 == 0 ? 1.0 : 0.35));
    }
    return out;
  }();
  return imgs;
}

const std::vector<cv::Mat>& images(Source s) { return s == Source::tartanair ? real_images() : synthetic_images(); }

/// Runs one detector; keeps the extractor objects alive between calls (as a tracker would).
class Runner {
 public:
  Detected run(Detector d, const cv::Mat& img) {
    Detected out;
    if (d == Detector::flowslam) {
      const flowslam::Features f = ours_.extract(img);
      for (const auto& kp : f.keypoints) {
        out.pts.emplace_back(kp.pt.x(), kp.pt.y());
        out.octaves.push_back(kp.octave);
      }
    } else {
      kps_.clear();
      cv_->detectAndCompute(img, cv::noArray(), kps_, desc_);
      for (const auto& kp : kps_) {
        out.pts.push_back(kp.pt);
        out.octaves.push_back(kp.octave);
      }
    }
    return out;
  }
  /// The timed call: detection and description, nothing else.
  void extract_only(Detector d, const cv::Mat& img) {
    if (d == Detector::flowslam) {
      flowslam::Features f = ours_.extract(img);
      benchmark::DoNotOptimize(f.descriptors.data());
    } else {
      kps_.clear();
      cv_->detectAndCompute(img, cv::noArray(), kps_, desc_);
      benchmark::DoNotOptimize(desc_.data);
    }
  }

 private:
  flowslam::OrbExtractor ours_{flowslam::OrbExtractor::Config{kFeatures, kScale, kLevels, 20, 7}};
  cv::Ptr<cv::ORB> cv_ = cv::ORB::create(kFeatures, kScale, kLevels, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);
  std::vector<cv::KeyPoint> kps_;
  cv::Mat desc_;
};

/// Zoom-in homographies about the image centre (rotation, zoom, perspective), checked to leave no empty border.
std::vector<cv::Matx33d> homographies(cv::Size sz) {
  const double cx = sz.width / 2.0, cy = sz.height / 2.0;
  const cv::Matx33d C(1, 0, cx, 0, 1, cy, 0, 0, 1), Ci(1, 0, -cx, 0, 1, -cy, 0, 0, 1);
  auto make = [&](double deg, double zoom, double px, double py) {
    const double t = deg * CV_PI / 180.0;
    const cv::Matx33d S(zoom * std::cos(t), -zoom * std::sin(t), 0, zoom * std::sin(t), zoom * std::cos(t), 0, px, py, 1);
    return C * S * Ci;
  };
  std::vector<cv::Matx33d> hs = {make(10.0, 1.3, 1e-4, 0.0), make(-20.0, 1.5, 0.0, 5e-5)};
  for (const auto& H : hs) {
    // Every output corner must come from inside the input image.
    const std::vector<cv::Point2d> corners = {{0, 0}, {sz.width - 1.0, 0}, {0, sz.height - 1.0},
                                              {sz.width - 1.0, sz.height - 1.0}};
    std::vector<cv::Point2d> back;
    cv::perspectiveTransform(corners, back, H.inv());
    for (const auto& p : back) {
      if (p.x < 0 || p.y < 0 || p.x > sz.width - 1 || p.y > sz.height - 1) std::abort();
    }
  }
  return hs;
}

struct Quality {
  double repeatability = 0.0, keypoints = 0.0;
};

Quality measure_quality(Detector d, Source s) {
  static std::map<std::pair<int, int>, Quality> cache;
  const auto key = std::make_pair(static_cast<int>(d), static_cast<int>(s));
  if (const auto it = cache.find(key); it != cache.end()) return it->second;
  Runner runner;
  const auto& imgs = images(s);
  long repeated = 0, counted = 0, n_kps = 0;
  const std::size_t n_img = std::min<std::size_t>(imgs.size(), 12);
  for (std::size_t i = 0; i < n_img; ++i) {
    const cv::Mat& img = imgs[i * imgs.size() / n_img];
    const Detected a = runner.run(d, img);
    n_kps += static_cast<long>(a.pts.size());
    for (const auto& H : homographies(img.size())) {
      cv::Mat warped;
      cv::warpPerspective(img, warped, H, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
      const Detected b = runner.run(d, warped);
      std::vector<cv::Point2f> mapped;
      cv::perspectiveTransform(a.pts, mapped, cv::Matx33f(H));
      for (const auto& q : mapped) {
        if (q.x < 0 || q.y < 0 || q.x >= static_cast<float>(img.cols) || q.y >= static_cast<float>(img.rows)) continue;
        ++counted;
        for (std::size_t j = 0; j < b.pts.size(); ++j) {
          const double tol = 2.0 * std::pow(static_cast<double>(kScale), b.octaves[j]);
          if (std::hypot(b.pts[j].x - q.x, b.pts[j].y - q.y) < tol) {
            ++repeated;
            break;
          }
        }
      }
    }
  }
  Quality q;
  q.repeatability = counted > 0 ? static_cast<double>(repeated) / static_cast<double>(counted) : 0.0;
  q.keypoints = n_img > 0 ? static_cast<double>(n_kps) / static_cast<double>(n_img) : 0.0;
  cache[key] = q;
  return q;
}

void BM_Extract(benchmark::State& state, Detector d, Source s) {
  const auto& imgs = images(s);
  if (imgs.empty()) {
    state.SkipWithError(("real data folder '" + tartanair_dir().string() +
                         "' is absent (set FLOWSLAM_DATA to the folder holding tartanair_hospital_P000_189)")
                            .c_str());
    return;
  }
  const int default_threads = cv::getNumThreads();
  const Quality q = measure_quality(d, s);  // outside the timed loop
  if (state.range(0) > 0) cv::setNumThreads(static_cast<int>(state.range(0)));
  Runner runner;
  std::size_t i = 0;
  for (auto _ : state) {
    runner.extract_only(d, imgs[i]);
    i = (i + 1) % imgs.size();
  }
  state.counters["keypoints"] = q.keypoints;
  state.counters["repeatability"] = q.repeatability;
  state.counters["cv_threads"] = cv::getNumThreads();
  cv::setNumThreads(default_threads);
}

void register_all() {
  const std::pair<Detector, const char*> dets[] = {{Detector::flowslam, "flowslam_orb"}, {Detector::cv_orb, "cv_ORB"}};
  const std::pair<Source, const char*> srcs[] = {{Source::tartanair, "tartanair"}, {Source::synthetic, "synthetic"}};
  for (const auto& [s, sname] : srcs) {
    for (const auto& [d, dname] : dets) {
      benchmark::RegisterBenchmark((std::string("BM_Extract/") + dname + "/" + sname).c_str(),
                                   [d = d, s = s](benchmark::State& st) { BM_Extract(st, d, s); })
          ->ArgName("threads")
          ->Arg(1)
          ->Arg(0)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->MinTime(1.0);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

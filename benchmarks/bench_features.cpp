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
// BM_Interleaved runs both extractors on each image one right after the other (the fair comparison on a shared
// machine, whose load changes between benchmarks); BM_Stages times flowslam's stages one by one (CPU time).
//
// Data: the real TartanAir hospital frames ($FLOWSLAM_DATA or ../shared/data,
// tartanair_hospital_P000_189/image_left/*.png; the benchmarks report an error naming the folder when it is
// absent) and synthetic textured images (tests/features/synthetic.hpp).
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <utility>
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

/// This thread's CPU time in ms (wall time elsewhere).
double thread_cpu_ms() {
#if defined(__linux__)
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
#else
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
#endif
}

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

/// Both extractors on the same image, one right after the other, image after image: on a shared machine the
/// two see the same load, unlike two benchmarks run one after the other. Counters: ms per image, wall and (for
/// threads:1, where all work stays on this thread) this thread's CPU time, and flowslam / cv::ORB.
void BM_Interleaved(benchmark::State& state, Source s) {
  const auto& imgs = images(s);
  if (imgs.empty()) {
    state.SkipWithError(("real data folder '" + tartanair_dir().string() + "' is absent").c_str());
    return;
  }
  const int default_threads = cv::getNumThreads();
  if (state.range(0) > 0) cv::setNumThreads(static_cast<int>(state.range(0)));
  Runner runner;
  double wall[2] = {0, 0}, cpu[2] = {0, 0};
  std::size_t i = 0, n = 0;
  for (auto _ : state) {
    for (int d = 0; d < 2; ++d) {
      const auto w0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_ms();
      runner.extract_only(d == 0 ? Detector::flowslam : Detector::cv_orb, imgs[i]);
      cpu[d] += thread_cpu_ms() - c0;
      wall[d] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
    }
    i = (i + 1) % imgs.size();
    ++n;
  }
  const auto per = [n](double v) { return n > 0 ? v / static_cast<double>(n) : 0.0; };
  state.counters["flowslam_ms"] = per(wall[0]);
  state.counters["cv_orb_ms"] = per(wall[1]);
  state.counters["ratio"] = wall[1] > 0 ? wall[0] / wall[1] : 0.0;
  if (state.range(0) == 1) {
    state.counters["flowslam_cpu_ms"] = per(cpu[0]);
    state.counters["cv_orb_cpu_ms"] = per(cpu[1]);
    state.counters["cpu_ratio"] = cpu[1] > 0 ? cpu[0] / cpu[1] : 0.0;
  }
  state.counters["cv_threads"] = cv::getNumThreads();
  cv::setNumThreads(default_threads);
}

/// Where the time goes: the extractor's stages one after the other, single-threaded, through the same public
/// functions `OrbExtractor::extract` calls (pyramid, FAST in cells, quadtree, orientation, blur + rBRIEF), each
/// timed over the image set; counters in ms of this thread's CPU time per image (CPU time: on a shared machine wall
/// time also counts the waits for a core). extract itself runs the FAST rows and the levels through
/// cv::parallel_for_ and reuses its buffers; the sum here is close to its single-thread time.
void BM_Stages(benchmark::State& state, Source s) {
  const auto& imgs = images(s);
  if (imgs.empty()) {
    state.SkipWithError(("real data folder '" + tartanair_dir().string() + "' is absent").c_str());
    return;
  }
  const int default_threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const flowslam::OrbExtractor ref{flowslam::OrbExtractor::Config{kFeatures, kScale, kLevels, 20, 7}};
  const auto& pattern = flowslam::detail::orb_pattern();
  flowslam::ImagePyramid pyr;
  flowslam::FastRowScratch fast_scratch;
  flowslam::QuadtreeScratch quad_scratch;
  std::vector<cv::KeyPoint> cand;
  std::vector<std::size_t> kept;
  std::vector<cv::Point> pts;
  std::vector<float> angles;
  cv::Mat blur_buf;
  flowslam::Descriptor desc;
  double t[5] = {0, 0, 0, 0, 0};
  std::size_t n = 0, i = 0;
  for (auto _ : state) {
    const cv::Mat& img = imgs[i];
    i = (i + 1) % imgs.size();
    double t0 = thread_cpu_ms();
    pyr.build(img, kLevels, kScale);
    double t1 = thread_cpu_ms();
    t[0] += t1 - t0;
    for (int l = 0; l < pyr.n_levels(); ++l) {
      const cv::Mat& lev = pyr.level(l);
      const auto g = flowslam::FastCellGrid::make(lev.size());
      cand.clear();
      for (int r = 0; r < (g.valid ? g.n_rows : 0); ++r) flowslam::detect_fast_cells_row(lev, g, r, 20, 7, fast_scratch, cand);
      const double t2 = thread_cpu_ms();
      flowslam::distribute_quadtree(cand, g.width, g.height, ref.features_per_level()[static_cast<std::size_t>(l)],
                                    quad_scratch, kept);
      const double t3 = thread_cpu_ms();
      pts.clear();
      angles.clear();
      cv::Rect box;
      for (const std::size_t k : kept) {
        const cv::Point p(cvRound(cand[k].pt.x) + g.min_border, cvRound(cand[k].pt.y) + g.min_border);
        pts.push_back(p);
        angles.push_back(flowslam::detail::intensity_centroid_angle(lev, p.x, p.y));
        box |= cv::Rect(p.x - 20, p.y - 20, 41, 41);
      }
      const double t4 = thread_cpu_ms();
      if (!pts.empty()) {
        box &= cv::Rect(0, 0, lev.cols, lev.rows);
        blur_buf.create(lev.size(), CV_8UC1);
        cv::Mat blurred = blur_buf(cv::Rect(0, 0, box.width, box.height));
        flowslam::detail::orb_blur(lev, box, blurred);
        for (std::size_t k = 0; k < pts.size(); ++k) {
          flowslam::detail::rbrief_describe(blurred.ptr<std::uint8_t>(pts[k].y - box.y) + (pts[k].x - box.x),
                                            static_cast<std::ptrdiff_t>(blurred.step1()), angles[k], pattern, desc.bytes.data());
          benchmark::DoNotOptimize(desc.bytes.data());
        }
      }
      const double t5 = thread_cpu_ms();
      t[1] += t2 - t1;
      t[2] += t3 - t2;
      t[3] += t4 - t3;
      t[4] += t5 - t4;
      t1 = t5;
    }
    ++n;
  }
  const char* names[5] = {"pyramid_ms", "fast_cells_ms", "quadtree_ms", "orientation_ms", "blur_rbrief_ms"};
  for (int k = 0; k < 5; ++k) state.counters[names[k]] = n > 0 ? t[k] / static_cast<double>(n) : 0.0;
  cv::setNumThreads(default_threads);
}

void register_all() {
  for (const auto& [s, sname] : {std::pair<Source, const char*>{Source::tartanair, "tartanair"}, {Source::synthetic, "synthetic"}}) {
    benchmark::RegisterBenchmark((std::string("BM_Interleaved/flowslam_vs_cv_ORB/") + sname).c_str(),
                                 [s = s](benchmark::State& st) { BM_Interleaved(st, s); })
        ->ArgName("threads")
        ->Arg(1)
        ->Arg(0)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->MinTime(2.0);
    benchmark::RegisterBenchmark((std::string("BM_Stages/flowslam_orb/") + sname).c_str(),
                                 [s = s](benchmark::State& st) { BM_Stages(st, s); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->MinTime(1.0);
  }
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

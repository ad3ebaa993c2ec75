// SPDX-License-Identifier: BSD-3-Clause
// flowslam_flow: FlowGRU dense flow for an image pair (colour-coded PNG), or its accuracy table on a TartanAir flow set.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <numeric>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video.hpp>

#include "flowslam/features/feature_grid.hpp"
#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/eval/evaluate.hpp"  // detail::json_number
#include "flowslam/eval/statistics.hpp"
#include "flowslam/frontend/flow_association.hpp"
#include "flowslam/flow/dis_flow.hpp"
#include "flowslam/flow/edge_aware_fill.hpp"
#include "flowslam/flow/flow_gru.hpp"

namespace fs = std::filesystem;
using namespace flowslam;

namespace {

constexpr const char* kUsage = R"(usage:
  flowslam_flow --pair A B --out flow.png [--weights W [--prior-weights P] [--droid-fnet F]] [--dis | --fill]
  flowslam_flow --eval DIR --json FILE [--weights W [--prior-weights P] [--droid-fnet F]] [--fill]
                [--sparsification PNG] [--max-pairs N]
                [--ks 1,2,4,8]

--pair   dense flow A → B (8-bit images, converted to gray) with the FlowGRU network (or --dis: OpenCV DIS
         medium), written as a colour-coded PNG: hue = direction, saturation = magnitude (full at the 95th
         percentile), brightness = confidence c_x·c_y (dark = unsure). Prints size, iterations and time.
--eval   DIR is a TartanAir sequence folder with image_left/%06d_left.png and flow_gt/k{1,2,4,8}/I_J.png (KITTI
         16-bit flow PNGs, valid = third channel). Runs FlowGRU (the default network, stop rule), OpenCV DIS
         (PRESET_MEDIUM) and pyramidal LK at FAST corners in the same process, one thread each, and writes the
         JSON {"pairs": {"1": {"epe", "fl3", "epe_top25_confidence", "dis_medium_epe", "corners_within_2px",
         "lk_corners_within_2px", "ms_per_pair"}, ...}, "details": {...}} (docs/flow.md). details.per_k also holds
         grid_oracle_corners_within_2px: the corners within 2 px of the true flow averaged over the network's cells
         and upsampled bilinearly: what a network that got every cell's mean flow right would reach (not a bound:
         a cell value other than the mean can fit a given corner better), and "association": the paper's rule at
         the association's own keypoints (ORB-SLAM3's level-0 FAST, 1000): the fraction of them re-detected within
         2 px of their true position (the most any flow can match), matched by the network's flow, and matched
         correctly (the chosen keypoint within 2 px of the true position), with DIS's correct fraction beside it.
--weights      FlowGRU safetensors (default: the source tree's models/flow/flowgru_s.safetensors)
--prior-weights P   a coarser FlowGRU whose flow seeds the --weights network's iterations (a cascade, e.g.
               --weights models/flow_fine/flowgru_s_fine.safetensors --prior-weights models/flow/flowgru_s.safetensors)
--droid-fnet F  DROID's feature encoder, for a network that matches with it (models/flow_droid; default:
               ../shared/data/weights/droid_encoders/droid_fnet.safetensors beside the source tree)
--fill         the network's flow where it is forward-backward consistent (Sundaram et al.'s test) and EpicFlow's
               edge-aware interpolation of those pixels elsewhere (EdgeAwareFill, docs/flow.md); also for --pair.
               ms_per_pair then includes the backward pass and the interpolation
--fill-confidence   the same, keeping the pixels with c_x·c_y ≥ 0.09 instead (no backward pass)
--sparsification PNG   also draw the sparsification curves (EPE of the x % most confident pixels vs x)
--max-pairs N  evaluate only the first N pairs of each k (quick checks)
)";

#ifndef FLOWSLAM_FLOW_DEFAULT_WEIGHTS
#define FLOWSLAM_FLOW_DEFAULT_WEIGHTS "models/flow/flowgru_s.safetensors"
#endif
#ifndef FLOWSLAM_DEFAULT_DROID_FNET
#define FLOWSLAM_DEFAULT_DROID_FNET "../shared/data/weights/droid_encoders/droid_fnet.safetensors"
#endif

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

/// CPU time of the calling thread (ms): the work itself, independent of what else holds the shared cores.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

GrayImageView view_of(const cv::Mat& g) { return {g.data, g.cols, g.rows, static_cast<std::ptrdiff_t>(g.step)}; }

/// 8-bit gray: the file decoded as BGR, then cv::COLOR_BGR2GRAY (ITU-R 601 luma; IMREAD_GRAYSCALE uses the PNG
/// decoder's own conversion, which rounds differently).
cv::Mat read_gray(const fs::path& p) {
  const cv::Mat c = cv::imread(p.string(), cv::IMREAD_COLOR);
  if (c.empty()) throw Error(p.string() + ": cannot read image");
  if (c.channels() == 1) return c;
  cv::Mat g;
  cv::cvtColor(c, g, cv::COLOR_BGR2GRAY);
  return g;
}

/// Colour-coded flow: hue = direction, saturation = |f| / p95(|f|) (clamped), value = 0.15 + 0.85·c_x·c_y.
cv::Mat colour_flow(const FlowField& f) {
  const std::size_t n = f.plane();
  std::vector<float> mag(n);
  for (std::size_t i = 0; i < n; ++i) mag[i] = std::hypot(f.flow[i], f.flow[n + i]);
  std::vector<float> sorted = mag;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n * 95 / 100), sorted.end());
  const float ref = std::max(sorted[n * 95 / 100], 1e-3f);
  cv::Mat hsv(f.height, f.width, CV_32FC3);
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(f.width) + static_cast<std::size_t>(x);
      float ang = std::atan2(f.flow[n + i], f.flow[i]) * 180.0f / static_cast<float>(CV_PI);
      if (ang < 0) ang += 360.0f;
      const float c = f.confidence[i] * f.confidence[n + i];
      hsv.at<cv::Vec3f>(y, x) = cv::Vec3f(ang, std::min(1.0f, mag[i] / ref), 0.15f + 0.85f * c);
    }
  cv::Mat bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  bgr.convertTo(bgr, CV_8UC3, 255.0);
  return bgr;
}

int run_pair(const fs::path& a, const fs::path& b, const fs::path& out, const fs::path& weights,
             const fs::path& prior_weights, const FlowGRUOptions& net_options, bool use_dis, bool fill,
             const EdgeAwareFillOptions& fill_options) {
  const cv::Mat g1 = read_gray(a);
  const cv::Mat g2 = read_gray(b);
  FlowField f;
  const auto t0 = Clock::now();
  if (use_dis) {
    DisFlow dis;
    f = dis.estimate(dis.prepare(g1), dis.prepare(g2));
  } else if (fill) {
    EdgeAwareFill<FlowGRUNet> filled(make_flow_gru(weights, prior_weights, net_options), fill_options);
    f = filled.estimate(filled.prepare(view_of(g1)), filled.prepare(view_of(g2)));
  } else {
    const auto net = make_flow_gru(weights, prior_weights, net_options);
    f = net->estimate(net->prepare(view_of(g1)), net->prepare(view_of(g2)));
  }
  const double ms = ms_since(t0);
  if (!cv::imwrite(out.string(), colour_flow(f))) throw Error(out.string() + ": cannot write");
  double mean_abs = 0.0;
  for (const float v : f.flow) mean_abs += std::abs(v);
  mean_abs /= static_cast<double>(f.flow.size());
  std::printf("%s: %dx%d, %d iterations, mean |flow component| %.4f px, %.1f ms (incl. loading the weights)\n",
              out.string().c_str(), f.width, f.height, f.iterations, mean_abs, ms);
  return 0;
}

struct PixelStat {
  float conf;  ///< c_x·c_y
  float epe;
};

struct KResult {
  int k = 0;
  int pairs = 0;
  double epe_sum = 0, dis_sum = 0, zero_sum = 0;
  double n_valid = 0, fl3 = 0, dis_fl3 = 0;
  double corners = 0, corners_ok = 0, lk_ok = 0;
  double oracle_ok = 0;  ///< corners the grid oracle (run_eval) puts within 2 px
  /// The association's own keypoints (ORB-SLAM3's level-0 FAST, 1000, FlowAssociation's extractor) and the paper's
  /// rule (closest target keypoint within 2 px of the predicted position), see association_figures.
  double assoc_keypoints = 0, assoc_redetected = 0, assoc_matched = 0, assoc_correct = 0, assoc_dis_correct = 0;
  /// min(c_x, c_y) at the source keypoint of each right and each wrong match: does the confidence rank them?
  std::vector<float> assoc_conf_correct, assoc_conf_wrong;
  std::vector<double> ms_stream, ms_cold, ms_dis, ms_lk, cpu_ms_stream;
  double iterations_sum = 0;
  double fill_seeds = 0, filled_fraction = 0;  ///< --fill: seeds per pair, fraction of the pixels interpolated
  std::vector<PixelStat> pixels;
  double epe_top25 = 0;
  std::vector<double> sparsification;  ///< EPE of the top x % for x = 1..100
};

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

void finish_sparsification(KResult& r) {
  auto& p = r.pixels;
  std::sort(p.begin(), p.end(), [](const PixelStat& a, const PixelStat& b) { return a.conf > b.conf; });
  r.sparsification.assign(100, 0.0);
  double acc = 0.0;
  std::size_t next = 1;
  for (std::size_t i = 0; i < p.size() && next <= 100; ++i) {
    acc += p[i].epe;
    while (next <= 100 && i + 1 >= (p.size() * next + 99) / 100) {
      r.sparsification[next - 1] = acc / static_cast<double>(i + 1);
      ++next;
    }
  }
  r.epe_top25 = r.sparsification[24];
  p.clear();
  p.shrink_to_fit();
}

void draw_sparsification(const std::vector<KResult>& results, const std::string& network, const std::string& sequence_name,
                         const fs::path& out) {
  const int W = 900, H = 560, L = 90, R = 30, T = 50, B = 70;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const double ymin = std::log10(0.3), ymax = std::log10(300.0);
  const auto px = [&](double x) { return L + static_cast<int>(std::lround(x / 100.0 * (W - L - R))); };
  const auto py = [&](double epe) {
    const double v = std::clamp(std::log10(std::max(epe, 1e-6)), ymin, ymax);
    return T + static_cast<int>(std::lround((ymax - v) / (ymax - ymin) * (H - T - B)));
  };
  for (const double g : {0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0}) {
    cv::line(img, {L, py(g)}, {W - R, py(g)}, cv::Scalar(225, 225, 225), 1);
    std::ostringstream s;
    s << g;
    cv::putText(img, s.str(), {L - 50, py(g) + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  }
  for (int x = 0; x <= 100; x += 10) {
    cv::line(img, {px(x), T}, {px(x), H - B}, cv::Scalar(235, 235, 235), 1);
    cv::putText(img, std::to_string(x), {px(x) - 10, H - B + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(60, 60, 60), 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, {L, T}, {W - R, H - B}, cv::Scalar(0, 0, 0), 1);
  cv::line(img, {px(25), T}, {px(25), H - B}, cv::Scalar(150, 150, 150), 1, cv::LINE_4);
  cv::putText(img, network + " on " + sequence_name + ": EPE of the x% most confident pixels",
              {L - 40, 30}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "x = % of valid pixels kept, most confident first (c_x * c_y)", {L + 170, H - 25}, cv::FONT_HERSHEY_SIMPLEX,
              0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "EPE px (log)", {5, T - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  const cv::Scalar colours[] = {cv::Scalar(200, 80, 0), cv::Scalar(0, 150, 0), cv::Scalar(0, 120, 230), cv::Scalar(40, 0, 200)};
  int row = 0;
  for (const KResult& r : results) {
    const cv::Scalar col = colours[row % 4];
    for (int x = 1; x < 100; ++x)
      cv::line(img, {px(x), py(r.sparsification[static_cast<std::size_t>(x - 1)])},
               {px(x + 1), py(r.sparsification[static_cast<std::size_t>(x)])}, col, 2, cv::LINE_AA);
    char buf[160];
    std::snprintf(buf, sizeof(buf), "k=%d: all %.1f px, top 25%% %.2f px", r.k, r.sparsification[99], r.epe_top25);
    cv::line(img, {L + 20, T + 20 + 20 * row}, {L + 50, T + 20 + 20 * row}, col, 2, cv::LINE_AA);
    cv::putText(img, buf, {L + 58, T + 25 + 20 * row}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    ++row;
  }
  if (!cv::imwrite(out.string(), img)) throw Error(out.string() + ": cannot write");
}

/// The paper's association rule at the association's keypoints: for each source keypoint with a true flow, the
/// target keypoint closest to p + flow within 2 px (none: not visible; the rule's own search, closest_keypoint).
/// `redetected`: a target keypoint lies within 2 px of the true position p + flow_gt (what a perfect flow can match:
/// the rule's ceiling); `matched`: the network's flow finds a keypoint; `correct`: that keypoint is also within 2 px
/// of the true position; `dis_correct`: the same for DIS. One-to-one resolution is left out (it only removes
/// matches).
void association_figures(const std::vector<Keypoint>& source, const std::vector<Keypoint>& target, const cv::Mat& gt,
                         const FlowField& f, const FlowField& fd, KResult& r) {
  const FeatureGrid grid(ImageBounds::from_size(gt.cols, gt.rows), target);
  const auto closest = [&](const Vec2f& q) { return closest_keypoint(grid, target, q, 2.0f); };
  const auto near_truth = [&](int k, const Vec2f& truth) {
    return k >= 0 && (target[static_cast<std::size_t>(k)].pt - truth).norm() < 2.0f;
  };
  for (const Keypoint& kp : source) {
    const int x = static_cast<int>(std::lround(kp.pt.x())), y = static_cast<int>(std::lround(kp.pt.y()));
    const cv::Vec3w g = gt.at<cv::Vec3w>(y, x);  // OpenCV order: valid, v, u
    if (g[0] == 0) continue;
    const Vec2f truth = kp.pt + Vec2f((static_cast<float>(g[2]) - 32768.0f) / 64.0f,
                                      (static_cast<float>(g[1]) - 32768.0f) / 64.0f);
    r.assoc_keypoints += 1;
    r.assoc_redetected += closest(truth) >= 0 ? 1 : 0;
    const int net = closest(kp.pt + f.flow_at(kp.pt));
    const bool right = near_truth(net, truth);
    r.assoc_matched += net >= 0 ? 1 : 0;
    r.assoc_correct += right ? 1 : 0;
    if (net >= 0) {
      const Vec2f c = f.confidence_at(kp.pt);
      (right ? r.assoc_conf_correct : r.assoc_conf_wrong).push_back(std::min(c.x(), c.y()));
    }
    r.assoc_dis_correct += near_truth(closest(kp.pt + fd.flow_at(kp.pt)), truth) ? 1 : 0;
  }
}

double mean_of(const std::vector<float>& v) {
  return v.empty() ? std::nan("") : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

int run_eval(const fs::path& dir, const fs::path& json, const fs::path& weights, const fs::path& prior_weights,
             const FlowGRUOptions& net_options, bool fill, const EdgeAwareFillOptions& fill_options,
             const fs::path& sparsification, int max_pairs,
             const std::vector<int>& ks) {
  cv::setNumThreads(1);
  const std::shared_ptr<FlowGRUNet> owned = make_flow_gru(weights, prior_weights, net_options);  // stop rule, 1 thread
  FlowGRUNet& net = *owned;
  EdgeAwareFill<FlowGRUNet> filler(owned, fill_options);
  const std::string network = (net.prior() ? net.prior()->config().name + " -> " + net.config().name : net.config().name) +
                              (fill ? " + edge-aware fill" : "");
  std::size_t filled_pixels = 0, fill_seeds = 0;
  DisFlow dis;              // PRESET_MEDIUM, confidence 1
  std::vector<KResult> results;
  std::map<int, cv::Mat> gray_cache;
  const auto gray = [&](int idx) -> const cv::Mat& {
    auto it = gray_cache.find(idx);
    if (it != gray_cache.end()) return it->second;
    if (gray_cache.size() > 32) gray_cache.clear();
    char name[32];
    std::snprintf(name, sizeof(name), "%06d_left.png", idx);
    return gray_cache.emplace(idx, read_gray(dir / "image_left" / name)).first->second;
  };
  FlowField f, fd;
  FlowGRUNet::FrameFeatures fa, fb;
  OrbExtractor association_extractor(OrbExtractorConfig::original_resolution_only(1000));  // FlowAssociation's
  for (const int k : ks) {
    const fs::path kdir = dir / "flow_gt" / ("k" + std::to_string(k));
    if (!fs::is_directory(kdir)) throw Error(kdir.string() + ": no such folder");
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(kdir))
      if (e.path().extension() == ".png") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (max_pairs > 0 && static_cast<int>(files.size()) > max_pairs) files.resize(static_cast<std::size_t>(max_pairs));
    KResult r;
    r.k = k;
    for (const fs::path& file : files) {
      int i = 0, j = 0;
      if (std::sscanf(file.filename().string().c_str(), "%d_%d.png", &i, &j) != 2)
        throw Error(file.string() + ": expected a name I_J.png");
      const cv::Mat g1 = gray(i);  // header copies: the cache may be cleared by the next call
      const cv::Mat g2 = gray(j);
      const cv::Mat gt = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
      if (gt.empty() || gt.type() != CV_16UC3 || gt.size() != g1.size())
        throw Error(file.string() + ": expected a 16-bit 3-channel KITTI flow PNG of the image size");
      // FlowGRU: the source frame's features are cached (as in SLAM); timed = encode the new frame + the pair.
      auto t0 = Clock::now();
      net.prepare(view_of(g1), fa);
      const double ms_a = ms_since(t0);
      t0 = Clock::now();
      const double cpu0 = thread_cpu_ms();
      net.prepare(view_of(g2), fb);
      net.estimate(fa, fb, f);
      if (fill) {
        filler.complete(fa, fb, g1, g2, f);
        filled_pixels += filler.filled_pixels();
        fill_seeds += filler.seeds();
      }
      const double ms_b = ms_since(t0);
      r.cpu_ms_stream.push_back(thread_cpu_ms() - cpu0);
      r.ms_stream.push_back(ms_b);
      r.ms_cold.push_back(ms_a + ms_b);
      r.iterations_sum += f.iterations;
      t0 = Clock::now();
      dis.estimate(dis.prepare(g1), dis.prepare(g2), fd);
      r.ms_dis.push_back(ms_since(t0));
      const std::size_t n = f.plane();
      const int w = f.width;
      const int cell = net.config().scale();
      cv::Mat cell_sum(gt.rows / cell, gt.cols / cell, CV_32FC3, cv::Scalar::all(0));  // Σu, Σv, count per grid cell
      for (int y = 0; y < gt.rows; ++y) {
        const auto* row = gt.ptr<cv::Vec3w>(y);  // OpenCV order: valid, v, u
        for (int x = 0; x < gt.cols; ++x) {
          if (row[x][0] == 0) continue;
          const float u = (static_cast<float>(row[x][2]) - 32768.0f) / 64.0f;
          const float v = (static_cast<float>(row[x][1]) - 32768.0f) / 64.0f;
          const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
          const float e = std::hypot(f.flow[p] - u, f.flow[n + p] - v);
          const float ed = std::hypot(fd.flow[p] - u, fd.flow[n + p] - v);
          r.epe_sum += e;
          r.dis_sum += ed;
          r.zero_sum += std::hypot(u, v);
          r.fl3 += e > 3.0f ? 1 : 0;
          r.dis_fl3 += ed > 3.0f ? 1 : 0;
          r.n_valid += 1;
          r.pixels.push_back({f.confidence[p] * f.confidence[n + p], e});
          if (y / cell < cell_sum.rows && x / cell < cell_sum.cols) cell_sum.at<cv::Vec3f>(y / cell, x / cell) += cv::Vec3f(u, v, 1.0f);
        }
      }
      // The grid oracle: the true flow averaged over each of the network's cells, upsampled as the network upsamples
      // (bilinear, align_corners = False, as cv::resize INTER_LINEAR): the corner figure of a network that got every
      // cell's mean flow right (not an upper bound: another cell value can fit a given corner better).
      cv::Mat oracle(cell_sum.size(), CV_32FC2);
      for (int cy = 0; cy < cell_sum.rows; ++cy)
        for (int cx = 0; cx < cell_sum.cols; ++cx) {
          const cv::Vec3f c = cell_sum.at<cv::Vec3f>(cy, cx);
          oracle.at<cv::Vec2f>(cy, cx) = c[2] > 0 ? cv::Vec2f(c[0] / c[2], c[1] / c[2]) : cv::Vec2f(0, 0);
        }
      cv::resize(oracle, oracle, gt.size(), 0, 0, cv::INTER_LINEAR);
      // FAST corners (threshold 10, NMS, 1000 strongest) in the source frame; LK window 21, 3 levels.
      t0 = Clock::now();
      std::vector<cv::KeyPoint> kps;
      cv::FAST(g1, kps, 10, true);
      cv::KeyPointsFilter::retainBest(kps, 1000);
      std::vector<cv::Point2f> p0, p1;
      for (const auto& kp : kps) p0.push_back(kp.pt);
      std::vector<unsigned char> status;
      std::vector<float> err;
      if (!p0.empty())
        cv::calcOpticalFlowPyrLK(g1, g2, p0, p1, status, err, cv::Size(21, 21), 3,
                                 cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01));
      r.ms_lk.push_back(ms_since(t0));
      for (std::size_t c = 0; c < p0.size(); ++c) {
        const int x = static_cast<int>(std::lround(p0[c].x));
        const int y = static_cast<int>(std::lround(p0[c].y));
        const cv::Vec3w g = gt.at<cv::Vec3w>(y, x);
        if (g[0] == 0) continue;
        const float u = (static_cast<float>(g[2]) - 32768.0f) / 64.0f;
        const float v = (static_cast<float>(g[1]) - 32768.0f) / 64.0f;
        r.corners += 1;
        const Vec2f fl = f.flow_at(Vec2f(p0[c].x, p0[c].y));
        if (std::hypot(fl.x() - u, fl.y() - v) < 2.0f) r.corners_ok += 1;
        const cv::Vec2f o = oracle.at<cv::Vec2f>(y, x);
        if (std::hypot(o[0] - u, o[1] - v) < 2.0f) r.oracle_ok += 1;
        if (status[c] != 0 && std::hypot(p1[c].x - p0[c].x - u, p1[c].y - p0[c].y - v) < 2.0f) r.lk_ok += 1;
      }
      association_figures(association_extractor.extract(g1).keypoints, association_extractor.extract(g2).keypoints, gt,
                          f, fd, r);
      ++r.pairs;
    }
    finish_sparsification(r);
    std::printf("k=%d: %d pairs  EPE %.2f (DIS-medium %.2f, zero %.2f)  fl3 %.3f  top25%% %.2f  corners<2px %.3f (LK %.3f, grid oracle %.3f)"
                "  %.1f ms/pair (CPU %.1f, cold %.1f, DIS %.1f, LK %.1f)  %.2f iterations\n",
                k, r.pairs, r.epe_sum / r.n_valid, r.dis_sum / r.n_valid, r.zero_sum / r.n_valid, r.fl3 / r.n_valid,
                r.epe_top25, r.corners_ok / std::max(1.0, r.corners), r.lk_ok / std::max(1.0, r.corners),
                r.oracle_ok / std::max(1.0, r.corners), median(r.ms_stream), median(r.cpu_ms_stream), median(r.ms_cold), median(r.ms_dis), median(r.ms_lk), r.iterations_sum / r.pairs);
    const double na = std::max(1.0, r.assoc_keypoints);
    std::printf("     association (level-0 FAST, 2-px rule): %.0f keypoints/pair, re-detected %.3f, matched %.3f, "
                "correct %.3f (DIS %.3f); confidence right %.3f, wrong %.3f, AUC %.3f\n",
                r.assoc_keypoints / std::max(1, r.pairs), r.assoc_redetected / na, r.assoc_matched / na,
                r.assoc_correct / na, r.assoc_dis_correct / na, mean_of(r.assoc_conf_correct),
                mean_of(r.assoc_conf_wrong), ranking_auc(r.assoc_conf_correct, r.assoc_conf_wrong));
    r.fill_seeds = static_cast<double>(fill_seeds) / std::max(1, r.pairs);
    r.filled_fraction = static_cast<double>(filled_pixels) / (static_cast<double>(f.plane()) * std::max(1, r.pairs));
    filled_pixels = fill_seeds = 0;
    if (fill)
      std::printf("     edge-aware fill: %.0f seeds/pair, %.3f of the pixels interpolated\n", r.fill_seeds,
                  r.filled_fraction);
    std::fflush(stdout);
    results.push_back(std::move(r));
  }
  std::ofstream js(json);
  if (!js) throw Error(json.string() + ": cannot write");
  js.setf(std::ios::fixed);
  js.precision(4);
  js << "{\n  \"pairs\": {\n";
  for (std::size_t q = 0; q < results.size(); ++q) {
    const KResult& r = results[q];
    js << "    \"" << r.k << "\": {\"epe\": " << r.epe_sum / r.n_valid << ", \"fl3\": " << r.fl3 / r.n_valid
       << ", \"epe_top25_confidence\": " << r.epe_top25 << ", \"dis_medium_epe\": " << r.dis_sum / r.n_valid
       << ", \"corners_within_2px\": " << r.corners_ok / std::max(1.0, r.corners)
       << ", \"lk_corners_within_2px\": " << r.lk_ok / std::max(1.0, r.corners) << ", \"ms_per_pair\": " << median(r.ms_stream)
       << "}" << (q + 1 < results.size() ? "," : "") << "\n";
  }
  js << "  },\n  \"details\": {\n    \"network\": \"" << network << "\", \"weights\": \"" << weights.string()
     << "\", \"weights_step\": " << net.step();
  if (net.prior())
    js << ", \"prior_weights\": \"" << prior_weights.string() << "\", \"prior_weights_step\": " << net.prior()->step();
  js << ",\n"
     << "    \"ms_per_pair\": \"median over pairs, one thread: encode the new frame + correlation + iterations + "
        "upsampling (source features cached), wall clock; cpu_ms_per_pair = the same in thread CPU time\",\n    \"per_k\": {\n";
  for (std::size_t q = 0; q < results.size(); ++q) {
    const KResult& r = results[q];
    js << "      \"" << r.k << "\": {\"pairs\": " << r.pairs << ", \"valid_pixels\": " << static_cast<long long>(r.n_valid)
       << ", \"corners\": " << static_cast<long long>(r.corners) << ", \"zero_flow_epe\": " << r.zero_sum / r.n_valid
       << ", \"dis_medium_fl3\": " << r.dis_fl3 / r.n_valid << ", \"mean_iterations\": " << r.iterations_sum / r.pairs
       << ", \"cpu_ms_per_pair\": " << median(r.cpu_ms_stream) << ", \"ms_per_pair_cold\": " << median(r.ms_cold) << ", \"dis_ms_per_pair\": " << median(r.ms_dis)
       << ", \"lk_ms_per_pair\": " << median(r.ms_lk)
       << ", \"grid_oracle_corners_within_2px\": " << r.oracle_ok / std::max(1.0, r.corners);
    if (fill) js << ", \"fill_seeds_per_pair\": " << r.fill_seeds << ", \"filled_fraction\": " << r.filled_fraction;
    const double na = std::max(1.0, r.assoc_keypoints);
    js << ", \"association\": {\"keypoints\": " << static_cast<long long>(r.assoc_keypoints)
       << ", \"redetected_within_2px\": " << r.assoc_redetected / na << ", \"matched\": " << r.assoc_matched / na
       << ", \"correct\": " << r.assoc_correct / na << ", \"dis_medium_correct\": " << r.assoc_dis_correct / na
       << ", \"confidence_correct\": " << detail::json_number(mean_of(r.assoc_conf_correct))
       << ", \"confidence_wrong\": " << detail::json_number(mean_of(r.assoc_conf_wrong))
       << ", \"confidence_auc\": " << detail::json_number(ranking_auc(r.assoc_conf_correct, r.assoc_conf_wrong)) << "}"
       << ", \"sparsification_epe_top_pct\": [";
    for (std::size_t x = 0; x < r.sparsification.size(); ++x) js << (x ? ", " : "") << r.sparsification[x];
    js << "]}" << (q + 1 < results.size() ? "," : "") << "\n";
  }
  js << "    }\n  }\n}\n";
  if (!sparsification.empty()) {
    fs::path folder = fs::absolute(dir).lexically_normal();
    if (folder.filename().empty()) folder = folder.parent_path();  // "…/seq/" → "seq"
    draw_sparsification(results, network, folder.filename().string(), sparsification);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::vector<std::string> args(argv + 1, argv + argc);
    fs::path pair_a, pair_b, out, eval_dir, json, sparsification;
    fs::path weights = FLOWSLAM_FLOW_DEFAULT_WEIGHTS;
    fs::path prior_weights;
    FlowGRUOptions net_options;  // defaults: stop rule (0.5 px / 20 iterations), one thread
    net_options.droid_fnet = FLOWSLAM_DEFAULT_DROID_FNET;
    bool use_dis = false;
    bool fill = false;
    EdgeAwareFillOptions fill_options;
    int max_pairs = 0;
    std::vector<int> ks{1, 2, 4, 8};
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      const auto next = [&]() -> std::string {
        if (i + 1 >= args.size()) throw Error(a + " needs a value");
        return args[++i];
      };
      if (a == "--pair") {
        pair_a = next();
        pair_b = next();
      } else if (a == "--out") {
        out = next();
      } else if (a == "--eval") {
        eval_dir = next();
      } else if (a == "--json") {
        json = next();
      } else if (a == "--weights") {
        weights = next();
      } else if (a == "--prior-weights") {
        prior_weights = next();
      } else if (a == "--droid-fnet") {
        net_options.droid_fnet = next();
      } else if (a == "--sparsification") {
        sparsification = next();
      } else if (a == "--max-pairs") {
        max_pairs = std::stoi(next());
      } else if (a == "--ks") {
        ks.clear();
        std::stringstream s(next());
        for (std::string t; std::getline(s, t, ',');) ks.push_back(std::stoi(t));
      } else if (a == "--dis") {
        use_dis = true;
      } else if (a == "--fill") {
        fill = true;
      } else if (a == "--fill-confidence") {
        fill = true;
        fill_options.keep = EdgeAwareFillOptions::Keep::confidence;
      } else if (a == "--help" || a == "-h") {
        std::cout << kUsage;
        return 0;
      } else {
        throw Error("unknown argument '" + a + "'");
      }
    }
    if (!pair_a.empty()) {
      if (out.empty()) throw Error("--pair needs --out");
      return run_pair(pair_a, pair_b, out, weights, prior_weights, net_options, use_dis, fill, fill_options);
    }
    if (!eval_dir.empty()) {
      if (json.empty()) throw Error("--eval needs --json");
      return run_eval(eval_dir, json, weights, prior_weights, net_options, fill, fill_options, sparsification, max_pairs, ks);
    }
    std::cerr << kUsage;
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "flowslam_flow: " << e.what() << "\n";
    return 1;
  }
}

// SPDX-License-Identifier: BSD-3-Clause
// Learned flow speed: FlowGRUNet per frame pair at 640×480 (source features cached, one thread) at the mean stop-rule
// iteration count on TartanAir hospital k = 1, its GFLOP/s against Eigen GEMMs of similar size, DIS-medium, and the
// same network in PyTorch CPU (tools/flowslam_flow/bench_flowgru_torch.py, run at the end of the same process).
// GCC 12 reports -Wmaybe-uninitialized inside its own avx512fintrin.h (`_mm512_undefined_ps`) for Eigen code
// compiled with -march=native on AVX-512: a known false positive, silenced for this file (as in bench_nn.cpp).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include <Eigen/Core>
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flowslam/flow/dis_flow.hpp"
#include "flowslam/flow/flow_gru.hpp"

namespace {

namespace fs = std::filesystem;
using namespace flowslam;

fs::path data_root() {
  if (const char* e = std::getenv("FLOWSLAM_DATA"); e != nullptr && *e != '\0') return e;
  return FLOWSLAM_DEFAULT_DATA_DIR;
}
fs::path hospital() { return data_root() / "tartanair_hospital_P000_189"; }
fs::path frame_path(int i) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d_left.png", i);
  return hospital() / "image_left" / name;
}
GrayImageView view_of(const cv::Mat& g) { return {g.data, g.cols, g.rows, static_cast<std::ptrdiff_t>(g.step)}; }

struct Frames {
  cv::Mat a, b;  // a 640×480 pair: hospital frames 100 → 101 (or a random shifted pair without the data)
  bool real = false;
};
const Frames& frames() {
  static const Frames f = [] {
    Frames r;
    r.a = cv::imread(frame_path(100).string(), cv::IMREAD_GRAYSCALE);
    r.b = cv::imread(frame_path(101).string(), cv::IMREAD_GRAYSCALE);
    r.real = !r.a.empty() && !r.b.empty();
    if (!r.real) {
      r.a = cv::Mat(480, 640, CV_8U);
      cv::randu(r.a, 0, 256);
      r.b = cv::Mat(480, 640, CV_8U);
      for (int y = 0; y < 480; ++y)
        for (int x = 0; x < 640; ++x) r.b.at<std::uint8_t>(y, x) = r.a.at<std::uint8_t>((y + 3) % 480, (x + 5) % 640);
    }
    return r;
  }();
  return f;
}

/// The weights benchmarked: FLOWSLAM_FLOW_WEIGHTS in the environment (e.g. the fine-grid model), else the default.
std::string weights_path() {
  if (const char* e = std::getenv("FLOWSLAM_FLOW_WEIGHTS"); e != nullptr && *e != '\0') return e;
  return FLOWSLAM_FLOW_WEIGHTS;
}

FlowGRUNet& net() {
  static FlowGRUNet n{fs::path(weights_path()), [] {
                        FlowGRUOptions o;  // DROID's encoder, read only by a network that matches with it
                        o.droid_fnet = data_root() / "weights" / "droid_encoders" / "droid_fnet.safetensors";
                        return o;
                      }()};
  return n;
}

/// Mean stop-rule iteration count over the hospital k = 1 pairs (0 when the data are absent).
double mean_iterations_k1() {
  const fs::path dir = hospital() / "flow_gt" / "k1";
  if (!fs::is_directory(dir)) return 0.0;
  FlowGRUNet& n = net();
  n.set_iterations(20, true);
  FlowGRUNet::FrameFeatures fa, fb;
  FlowField f;
  double sum = 0.0;
  int pairs = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    int i = 0, j = 0;
    if (std::sscanf(e.path().filename().string().c_str(), "%d_%d.png", &i, &j) != 2) continue;
    const cv::Mat g1 = cv::imread(frame_path(i).string(), cv::IMREAD_GRAYSCALE);
    const cv::Mat g2 = cv::imread(frame_path(j).string(), cv::IMREAD_GRAYSCALE);
    if (g1.empty() || g2.empty()) continue;
    n.prepare(view_of(g1), fa);
    n.prepare(view_of(g2), fb);
    n.estimate(fa, fb, f);
    sum += f.iterations;
    ++pairs;
  }
  return pairs > 0 ? sum / pairs : 0.0;
}

void set_gflops(benchmark::State& state, double flops) {
  state.counters["GFLOP/s"] = benchmark::Counter(flops * static_cast<double>(state.iterations()) * 1e-9,
                                                 benchmark::Counter::kIsRate);
}

/// One frame pair with the previous frame's features cached: encode the new frame + correlation + N iterations +
/// upsampling of flow and confidence to 640×480.
void BM_FlowGRU_PairCached(benchmark::State& state) {
  const int iters = static_cast<int>(state.range(0));
  FlowGRUNet& n = net();
  n.set_iterations(iters, false);
  const Frames& fr = frames();
  FlowGRUNet::FrameFeatures fa, fb;
  FlowField out;
  n.prepare(view_of(fr.a), fa);
  n.prepare(view_of(fr.b), fb);
  n.estimate(fa, fb, out);  // warm-up
  for (auto _ : state) {
    n.prepare(view_of(fr.b), fb);
    n.estimate(fa, fb, out);
    benchmark::DoNotOptimize(out.flow.data());
  }
  state.counters["iterations"] = iters;
  set_gflops(state, n.flops(640, 480, iters));
}

/// The parts: one encoder pass, and the pair without encoding at 1 iteration (pyramid + 1 iteration + upsampling).
void BM_FlowGRU_Encode(benchmark::State& state) {
  FlowGRUNet& n = net();
  const Frames& fr = frames();
  FlowGRUNet::FrameFeatures fb;
  n.prepare(view_of(fr.b), fb);
  for (auto _ : state) {
    n.prepare(view_of(fr.b), fb);
    benchmark::DoNotOptimize(fb.fmap.data());
  }
  const double cells = (640.0 / n.config().scale()) * (480.0 / n.config().scale());  // 1200 for S, 4800 fine
  set_gflops(state, n.flops(640, 480, 0) - 2.0 * cells * cells * n.config().feat_dim);  // the encoder alone
}
void BM_FlowGRU_EstimateOnly(benchmark::State& state) {
  const int iters = static_cast<int>(state.range(0));
  FlowGRUNet& n = net();
  n.set_iterations(iters, false);
  const Frames& fr = frames();
  FlowGRUNet::FrameFeatures fa, fb;
  FlowField out;
  n.prepare(view_of(fr.a), fa);
  n.prepare(view_of(fr.b), fb);
  n.estimate(fa, fb, out);
  for (auto _ : state) {
    n.estimate(fa, fb, out);
    benchmark::DoNotOptimize(out.flow.data());
  }
}

void BM_DIS_Medium(benchmark::State& state) {
  cv::setNumThreads(1);
  DisFlow dis;
  const Frames& fr = frames();
  const auto a = dis.prepare(fr.a);
  const auto b = dis.prepare(fr.b);
  FlowField out;
  dis.estimate(a, b, out);
  for (auto _ : state) {
    dis.estimate(a, b, out);
    benchmark::DoNotOptimize(out.flow.data());
  }
}

/// Eigen GEMM C (m × n) = A (m × k) · B (k × n), single thread (no OpenMP): the network's own shapes and a square one.
void BM_EigenGemm(benchmark::State& state) {
  const Eigen::Index m = state.range(0), k = state.range(1), n = state.range(2);
  Eigen::MatrixXf a = Eigen::MatrixXf::Random(m, k);
  Eigen::MatrixXf b = Eigen::MatrixXf::Random(k, n);
  Eigen::MatrixXf c(m, n);
  c.noalias() = a * b;
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
  }
  set_gflops(state, 2.0 * static_cast<double>(m * k * n));
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const double mean_it = mean_iterations_k1();
  const int n_it = mean_it > 0.0 ? static_cast<int>(std::lround(mean_it)) : 12;
  std::printf("FlowGRU weights %s (step %ld); frames: %s; mean stop-rule iterations on hospital k=1: %.2f -> N = %d\n",
              weights_path().c_str(), net().step(), frames().real ? "hospital 100->101" : "random (data absent)", mean_it,
              n_it);
  std::printf("FLOP per cached pair at N: %.3f GFLOP (1 encoder pass + volume + N iterations)\n",
              net().flops(640, 480, n_it) * 1e-9);
  std::fflush(stdout);
  benchmark::RegisterBenchmark("BM_FlowGRU_PairCached", BM_FlowGRU_PairCached)->Arg(n_it)->Arg(20)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_FlowGRU_Encode", BM_FlowGRU_Encode)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_FlowGRU_EstimateOnly", BM_FlowGRU_EstimateOnly)->Arg(1)->Arg(n_it)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_DIS_Medium", BM_DIS_Medium)->Unit(benchmark::kMillisecond);
  // menc_corr (32×147 · 147×1200), the correlation volume (1200×32 · 32×1200), an encoder-like 3×3 conv
  // (16×144 · 144×4800), and a square 512³ for the machine's GEMM peak.
  benchmark::RegisterBenchmark("BM_EigenGemm", BM_EigenGemm)
      ->Args({32, 147, 1200})
      ->Args({1200, 32, 1200})
      ->Args({16, 144, 4800})
      ->Args({512, 512, 512})
      ->Unit(benchmark::kMillisecond);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  // The same network in PyTorch, same weights, same thread count and iterations, in the same run.
  const char* skip = std::getenv("FLOWSLAM_BENCH_NO_TORCH");
  if ((skip == nullptr || *skip == '\0') && fs::exists("/usr/bin/python3")) {
    std::string cmd = "/usr/bin/python3 " + std::string(FLOWSLAM_FLOW_TORCH_SCRIPT) + " --weights " + weights_path() +
                      " --threads 1 --iters " + std::to_string(n_it);
    // The exact gray frames the C++ benchmarks used, as binary PGM (the script needs no image library).
    const fs::path tmp = fs::temp_directory_path() / ("flowslam_bench_flow_" + std::to_string(::getpid()));
    fs::create_directories(tmp);
    cv::imwrite((tmp / "a.pgm").string(), frames().a);
    cv::imwrite((tmp / "b.pgm").string(), frames().b);
    cmd += " --image1 " + (tmp / "a.pgm").string() + " --image2 " + (tmp / "b.pgm").string();
    std::printf("PyTorch: %s\n", cmd.c_str());
    std::fflush(stdout);
    if (std::system(cmd.c_str()) != 0) std::printf("PyTorch comparison failed\n");
    fs::remove_all(tmp);
  }
  return 0;
}

// SPDX-License-Identifier: BSD-3-Clause
// nn/ kernel speed: conv2d (im2col + GEMM vs a direct loop vs Eigen's TensorBase::convolve vs the bare GEMM) at
// DROID-like layer sizes, the DROID encoders at 640×480 and 128×96, the ConvGRU step, the correlation pyramid —
// 1 and 2 threads where the kernel is parallel. Weights are random (speed does not depend on their values). Every
// benchmark warms its buffers up before timing and reports wall time (GFLOP/s per wall second), so the thread
// counts compare fairly.
// GCC 12 reports -Wmaybe-uninitialized inside its own avx512fintrin.h (`_mm512_undefined_ps`) for every Eigen GEMM
// compiled with -march=native on AVX-512 (FLOWSLAM_NATIVE_ARCH=ON): a known false positive, silenced for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <array>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "flowslam/nn/nn.hpp"

namespace {

using namespace flowslam;

template <class T>
void fill(T& t, unsigned seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-scale, scale);
  for (Index i = 0; i < t.size(); ++i) t.data()[i] = u(rng);
}

Conv2d<float> random_conv(Index o, Index i, Index k, int stride, unsigned seed) {
  Tensor4<float> w(o, i, k, k);
  fill(w, seed, 0.1f);
  Tensor1<float> b(o);
  fill(b, seed + 1, 0.1f);
  return Conv2d<float>(w, b, {.stride = stride, .padding = static_cast<int>(k / 2)});
}

void set_gflops(benchmark::State& state, double flops_per_iter) {
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops_per_iter, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
}

// Args: C_in, C_out, H, W, threads. DROID fnet at 640×480: layer1 32→32 @ 240×320, layer2 64→64 @ 120×160,
// layer3 128→128 @ 60×80.
void droid_layer_args(benchmark::internal::Benchmark* b) {
  for (const int threads : {1, 2}) {
    b->Args({32, 32, 240, 320, threads});
    b->Args({64, 64, 120, 160, threads});
    b->Args({128, 128, 60, 80, threads});
  }
  b->ArgNames({"cin", "cout", "h", "w", "threads"});
}

void BM_Conv3x3_Im2colGemm(benchmark::State& state) {
  const Index c = state.range(0), o = state.range(1), h = state.range(2), w = state.range(3);
  const auto conv = random_conv(o, c, 3, 1, 1);
  Tensor3<float> in(c, h, w), out;
  fill(in, 3);
  ThreadPool pool(static_cast<int>(state.range(4)));
  Workspace<float> ws(&pool);
  conv.forward(cview(in), out, ws);  // warm-up: buffers sized and touched outside the timing
  for (auto _ : state) {
    conv.forward(cview(in), out, ws);
    benchmark::DoNotOptimize(out.data());
  }
  set_gflops(state, conv.flops(h, w));
}
BENCHMARK(BM_Conv3x3_Im2colGemm)->Apply(droid_layer_args)->Unit(benchmark::kMillisecond)->UseRealTime();

/// A direct loop, written as a reasonable person would without im2col: per (output, input channel, tap), a
/// vectorisable row update on the zero-padded input.
void BM_Conv3x3_DirectLoop(benchmark::State& state) {
  const Index c = state.range(0), o = state.range(1), h = state.range(2), w = state.range(3);
  const auto conv = random_conv(o, c, 3, 1, 1);
  Tensor3<float> in(c, h, w), padded(c, h + 2, w + 2), out(o, h, w);
  fill(in, 3);
  out.setZero();
  for (auto _ : state) {
    padded.setZero();
    for (Index ci = 0; ci < c; ++ci)
      for (Index y = 0; y < h; ++y)
        for (Index x = 0; x < w; ++x) padded(ci, y + 1, x + 1) = in(ci, y, x);
    const float* wt = conv.weight().data();
    for (Index oc = 0; oc < o; ++oc) {
      float* dst = out.data() + oc * h * w;
      std::fill(dst, dst + h * w, conv.bias()(oc));
      for (Index ci = 0; ci < c; ++ci)
        for (Index i = 0; i < 3; ++i)
          for (Index j = 0; j < 3; ++j) {
            const float k = wt[((oc * c + ci) * 3 + i) * 3 + j];
            for (Index y = 0; y < h; ++y) {
              const float* src = padded.data() + (ci * (h + 2) + y + i) * (w + 2) + j;
              float* row = dst + y * w;
              for (Index x = 0; x < w; ++x) row[x] += k * src[x];
            }
          }
    }
    benchmark::DoNotOptimize(out.data());
  }
  set_gflops(state, conv.flops(h, w));
}
BENCHMARK(BM_Conv3x3_DirectLoop)->Args({32, 32, 240, 320, 1})->Args({64, 64, 120, 160, 1})->Args({128, 128, 60, 80, 1})
    ->ArgNames({"cin", "cout", "h", "w", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();

/// Eigen's TensorBase::convolve: per output channel, a valid 3-D convolution of the padded (C, H+2, W+2) input
/// with that channel's (C, 3, 3) kernel (the channel sum is the convolution along dimension 0).
void BM_Conv3x3_EigenTensorConvolve(benchmark::State& state) {
  const Index c = state.range(0), o = state.range(1), h = state.range(2), w = state.range(3);
  const auto conv = random_conv(o, c, 3, 1, 1);
  Tensor3<float> in(c, h, w), out(o, h, w);
  fill(in, 3);
  const std::array<std::pair<Index, Index>, 3> pad{{{0, 0}, {1, 1}, {1, 1}}};
  const std::array<Index, 3> dims{0, 1, 2};
  std::vector<Tensor3<float>> kernels;
  for (Index oc = 0; oc < o; ++oc) {
    Tensor3<float> k(c, 3, 3);
    std::copy(conv.weight().data() + oc * c * 9, conv.weight().data() + (oc + 1) * c * 9, k.data());
    kernels.push_back(std::move(k));
  }
  Tensor3<float> padded(c, h + 2, w + 2);
  for (auto _ : state) {
    padded = in.pad(pad);
    for (Index oc = 0; oc < o; ++oc) {
      TensorView3<float> dst(out.data() + oc * h * w, 1, h, w);
      dst = padded.convolve(kernels[static_cast<std::size_t>(oc)], dims) + conv.bias()(oc);
    }
    benchmark::DoNotOptimize(out.data());
  }
  set_gflops(state, conv.flops(h, w));
}
BENCHMARK(BM_Conv3x3_EigenTensorConvolve)->Args({32, 32, 240, 320, 1})->Args({128, 128, 60, 80, 1})
    ->ArgNames({"cin", "cout", "h", "w", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

/// The bare GEMM of the same size (O × 9C times 9C × HW), through Eigen's public product: the ceiling.
void BM_Conv3x3_BareEigenGemm(benchmark::State& state) {
  const Index c = state.range(0), o = state.range(1), h = state.range(2), w = state.range(3);
  RowMatrix<float> a(o, 9 * c), b(9 * c, h * w), r(o, h * w);
  a.setRandom();
  b.setRandom();
  r.noalias() = a * b;
  for (auto _ : state) {
    r.noalias() = a * b;
    benchmark::DoNotOptimize(r.data());
  }
  set_gflops(state, 2.0 * static_cast<double>(o * 9 * c * h * w));
}
BENCHMARK(BM_Conv3x3_BareEigenGemm)->Args({32, 32, 240, 320, 1})->Args({64, 64, 120, 160, 1})
    ->Args({128, 128, 60, 80, 1})->ArgNames({"cin", "cout", "h", "w", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();

/// DROID BasicEncoder; Args: W, H, threads, 0 = fnet (instance norm, D = 128) / 1 = cnet (no norm, D = 256).
void BM_DroidEncoder(benchmark::State& state) {
  const Index w = state.range(0), h = state.range(1);
  const bool cnet = state.range(3) != 0;
  SafeTensorsWriter wr;
  unsigned seed = 100;
  const auto add = [&](const std::string& name, Index o, Index i, Index k) {
    Tensor4<float> wt(o, i, k, k);
    fill(wt, seed++, 0.1f);
    Tensor1<float> b(o);
    fill(b, seed++, 0.1f);
    wr.add(name + ".weight", wt);
    wr.add(name + ".bias", b);
  };
  add("conv1", 32, 3, 7);
  for (const std::string l : {"layer1.0", "layer1.1"}) {
    add(l + ".conv1", 32, 32, 3);
    add(l + ".conv2", 32, 32, 3);
  }
  const std::array<std::array<Index, 2>, 2> stages{{{32, 64}, {64, 128}}};
  for (std::size_t s = 0; s < 2; ++s) {
    const std::string l = "layer" + std::to_string(s + 2);
    const Index ci = stages[s][0], co = stages[s][1];
    add(l + ".0.conv1", co, ci, 3);
    add(l + ".0.conv2", co, co, 3);
    add(l + ".0.downsample.0", co, ci, 1);
    add(l + ".1.conv1", co, co, 3);
    add(l + ".1.conv2", co, co, 3);
  }
  add("conv2", cnet ? 256 : 128, 128, 1);
  auto enc = BasicEncoder<float>::load(SafeTensors::from_bytes(wr.bytes(), "random"),
                                       cnet ? NormKind::kNone : NormKind::kInstance);
  Tensor3<float> image(3, h, w), out;
  fill(image, 7, 2.0f);
  ThreadPool pool(static_cast<int>(state.range(2)));
  Workspace<float> ws(&pool);
  enc.forward(cview(image), out, ws);
  for (auto _ : state) {
    enc.forward(cview(image), out, ws);
    benchmark::DoNotOptimize(out.data());
  }
  set_gflops(state, enc.flops(h, w));
}
BENCHMARK(BM_DroidEncoder)
    ->Args({640, 480, 1, 0})->Args({640, 480, 2, 0})->Args({640, 480, 1, 1})->Args({640, 480, 2, 1})
    ->Args({128, 96, 1, 0})->Args({128, 96, 2, 0})
    ->ArgNames({"w", "h", "threads", "cnet"})->Unit(benchmark::kMillisecond)->UseRealTime();

/// One ConvGRU step; Args: hidden, input, H, W, threads.
void BM_ConvGruStep(benchmark::State& state) {
  const Index hd = state.range(0), in = state.range(1), h = state.range(2), w = state.range(3);
  const ConvGru<float> gru(random_conv(hd, hd + in, 3, 1, 1), random_conv(hd, hd + in, 3, 1, 2),
                           random_conv(hd, hd + in, 3, 1, 3));
  Tensor3<float> state_h(hd, h, w), x(in, h, w);
  fill(state_h, 4);
  fill(x, 5);
  ThreadPool pool(static_cast<int>(state.range(4)));
  Workspace<float> ws(&pool);
  gru.step(state_h, cview(x), ws);
  for (auto _ : state) {
    gru.step(state_h, cview(x), ws);
    benchmark::DoNotOptimize(state_h.data());
  }
  set_gflops(state, gru.flops(h, w));
}
BENCHMARK(BM_ConvGruStep)
    ->Args({32, 48, 30, 40, 1})->Args({64, 96, 60, 80, 1})->Args({64, 96, 60, 80, 2})->Args({128, 320, 60, 80, 1})
    ->ArgNames({"hidden", "input", "h", "w", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();

/// All-pairs volume + pyramid; Args: D, H, W, levels, threads.
void BM_CorrPyramidBuild(benchmark::State& state) {
  const Index d = state.range(0), h = state.range(1), w = state.range(2);
  Tensor3<float> f1(d, h, w), f2(d, h, w);
  fill(f1, 8);
  fill(f2, 9);
  ThreadPool pool(static_cast<int>(state.range(4)));
  Workspace<float> ws(&pool);
  CorrPyramid<float> corr;
  corr.build(cview(f1), cview(f2), static_cast<int>(state.range(3)), CorrPyramid<float>::kDroidScale, ws);
  for (auto _ : state) {
    corr.build(cview(f1), cview(f2), static_cast<int>(state.range(3)), CorrPyramid<float>::kDroidScale, ws);
    benchmark::DoNotOptimize(corr.level(0).data());
  }
  set_gflops(state, 2.0 * static_cast<double>(d) * static_cast<double>(h * w) * static_cast<double>(h * w));
}
BENCHMARK(BM_CorrPyramidBuild)
    ->Args({32, 30, 40, 3, 1})->Args({128, 60, 80, 4, 1})->Args({128, 60, 80, 4, 2})
    ->ArgNames({"d", "h", "w", "levels", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();

/// Radius lookup; Args: H, W, levels, radius, threads.
void BM_CorrLookup(benchmark::State& state) {
  const Index h = state.range(0), w = state.range(1);
  Tensor3<float> f1(32, h, w), f2(32, h, w), coords(2, h, w), out;
  fill(f1, 8);
  fill(f2, 9);
  std::mt19937 rng(10);
  std::uniform_real_distribution<float> jitter(-2.0f, 2.0f);
  for (Index y = 0; y < h; ++y)
    for (Index x = 0; x < w; ++x) {
      coords(0, y, x) = static_cast<float>(x) + jitter(rng);
      coords(1, y, x) = static_cast<float>(y) + jitter(rng);
    }
  ThreadPool pool(static_cast<int>(state.range(4)));
  Workspace<float> ws(&pool);
  CorrPyramid<float> corr;
  corr.build(cview(f1), cview(f2), static_cast<int>(state.range(2)), CorrPyramid<float>::kDroidScale, ws);
  corr.lookup(cview(coords), static_cast<int>(state.range(3)), out, &pool);
  for (auto _ : state) {
    corr.lookup(cview(coords), static_cast<int>(state.range(3)), out, &pool);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_CorrLookup)
    ->Args({30, 40, 3, 3, 1})->Args({60, 80, 4, 3, 1})->Args({60, 80, 4, 3, 2})
    ->ArgNames({"h", "w", "levels", "radius", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();

/// RAFT's upflow8 at 640×480 from an 80×60 grid.
void BM_UpsampleBilinear8x(benchmark::State& state) {
  Tensor3<float> flow(2, 60, 80), out;
  fill(flow, 11);
  resize_bilinear(cview(flow), 480, 640, true, out, 8.0f);
  for (auto _ : state) {
    resize_bilinear(cview(flow), 480, 640, true, out, 8.0f);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_UpsampleBilinear8x)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

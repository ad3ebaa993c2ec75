// SPDX-License-Identifier: BSD-3-Clause
// nn/ convolution: im2col + GEMM, pointwise and depthwise paths against a naive direct convolution.
#include <cstring>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/nn/layers/conv2d.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "reference.hpp"

using namespace flowslam;
using namespace flowslam::nn_test;

namespace {

struct ConvCase {
  const char* name;
  Index c, o, kh, kw, h, w;
  int stride, padding, dilation, groups;
  bool bias;
};

// Every path and edge: 3×3 same, the 7×7/2 stem, 1×1 (GEMM on the input), strided 1×1 (im2col), odd sizes,
// dilation, groups, depthwise (with a channel multiplier, strided), no bias, no padding, rectangular kernels,
// and layers large enough to be split into several tiles.
const std::vector<ConvCase> kCases = {
    {"3x3 same", 3, 5, 3, 3, 7, 9, 1, 1, 1, 1, true},
    {"7x7/2 stem, odd size", 3, 8, 7, 7, 13, 11, 2, 3, 1, 1, true},
    {"1x1 pointwise", 6, 4, 1, 1, 5, 7, 1, 0, 1, 1, true},
    {"1x1 stride 2 (odd size)", 6, 4, 1, 1, 9, 7, 2, 0, 1, 1, true},
    {"3x3/2, odd size", 4, 6, 3, 3, 11, 9, 2, 1, 1, 1, true},
    {"3x3 dilation 2", 3, 4, 3, 3, 10, 8, 1, 2, 2, 1, true},
    {"3x3 groups 2", 4, 6, 3, 3, 6, 7, 1, 1, 1, 2, true},
    {"1x1 groups 3", 6, 9, 1, 1, 4, 5, 1, 0, 1, 3, true},
    {"depthwise 3x3", 6, 6, 3, 3, 8, 9, 1, 1, 1, 6, true},
    {"depthwise 3x3/2 multiplier 2", 5, 10, 3, 3, 9, 11, 2, 1, 1, 5, true},
    {"depthwise 5x5 dilation 2", 4, 4, 5, 5, 12, 10, 1, 4, 2, 4, true},
    {"no bias", 3, 4, 3, 3, 6, 6, 1, 1, 1, 1, false},
    {"valid (no padding)", 2, 3, 3, 3, 6, 8, 1, 0, 1, 1, true},
    {"rectangular 1x5", 3, 4, 1, 5, 6, 9, 1, 2, 1, 1, true},
    {"rectangular 3x1/2", 3, 4, 3, 1, 9, 6, 2, 1, 1, 1, true},
    {"padding larger than kernel", 2, 3, 3, 3, 5, 5, 1, 3, 1, 1, true},
    {"multi-tile 3x3", 16, 8, 3, 3, 40, 50, 1, 1, 1, 1, true},
    {"multi-tile 1x1", 8, 6, 1, 1, 64, 70, 1, 0, 1, 1, true},
    {"1-pixel input", 3, 4, 3, 3, 1, 1, 1, 1, 1, 1, true},
    // Few outputs (O·kh·kw ≤ 64): one GEMM for every tap's plane, then shifted sums; several column tiles.
    {"few outputs 3x3, multi-tile", 12, 4, 3, 3, 45, 50, 1, 1, 1, 1, true},
    {"few outputs 5x3 dilation 2", 3, 2, 5, 3, 9, 11, 1, 1, 2, 1, true},
    // Depthwise stride 1 in blocks of 4 rows × 16 columns: sizes that fill neither.
    {"depthwise 3x3, 7 rows × 37 columns", 3, 3, 3, 3, 7, 37, 1, 1, 1, 3, true},
    {"depthwise 3x3 valid, 2 rows", 2, 4, 3, 3, 4, 18, 1, 0, 1, 2, false},
};

template <class S>
Conv2d<S> random_conv(const ConvCase& k, std::mt19937& rng, Activation act = Activation::kNone) {
  Tensor4<S> w(k.o, k.c / k.groups, k.kh, k.kw);
  fill_uniform(w, rng);
  Tensor1<S> b;
  if (k.bias) {
    b.resize(k.o);
    fill_uniform(b, rng);
  }
  return Conv2d<S>(w, b, {.stride = k.stride, .padding = k.padding, .dilation = k.dilation, .groups = k.groups,
                          .activation = act});
}

}  // namespace

TEMPLATE_TEST_CASE("conv2d matches a naive direct convolution", "[nn][conv]", float, double) {
  using S = TestType;
  std::mt19937 rng(7);
  Workspace<S> ws;
  for (const ConvCase& k : kCases) {
    INFO(k.name);
    const Conv2d<S> conv = random_conv<S>(k, rng);
    Tensor3<S> in(k.c, k.h, k.w);
    fill_uniform(in, rng);
    Tensor3<S> out;
    conv.forward(cview(in), out, ws);
    const Map3 ref = conv2d_naive(to_map(in), conv.weight(), k.bias ? &conv.bias() : nullptr, k.stride, k.padding,
                                  k.dilation, k.groups);
    REQUIRE(out.dimension(0) == ref.c);
    REQUIRE(out.dimension(1) == ref.h);
    REQUIRE(out.dimension(2) == ref.w);
    CHECK(max_rel_diff(out, ref) < kRelTol<S>);
  }
}

TEMPLATE_TEST_CASE("conv2d fuses its activation after the bias", "[nn][conv]", float, double) {
  using S = TestType;
  std::mt19937 rng(11);
  Workspace<S> ws;
  const ConvCase k{"3x3", 4, 5, 3, 3, 6, 7, 1, 1, 1, 1, true};
  for (const Activation act : {Activation::kRelu, Activation::kTanh, Activation::kSigmoid}) {
    // (groups, outputs): shifted-GEMM path (5·9 ≤ 64 rows), im2col path (8·9 > 64), depthwise path
    for (const auto& [groups, outputs] : {std::pair<int, Index>{1, 5}, {1, 8}, {4, 4}}) {
      ConvCase kk = k;
      kk.groups = groups;
      kk.o = outputs;
      std::mt19937 rng_a(3);
      std::mt19937 rng_b(3);
      const Conv2d<S> plain = random_conv<S>(kk, rng_a);
      const Conv2d<S> fused = random_conv<S>(kk, rng_b, act);
      Tensor3<S> in(kk.c, kk.h, kk.w);
      fill_uniform(in, rng, -2.0, 2.0);
      Tensor3<S> a, b;
      plain.forward(cview(in), a, ws);
      fused.forward(cview(in), b, ws);
      Map3 ref = to_map(a);
      for (double& v : ref.v)
        v = act == Activation::kRelu ? std::max(v, 0.0) : act == Activation::kTanh ? std::tanh(v) : sigmoid(v);
      CHECK(max_abs_diff(b, ref) < (std::is_same_v<S, float> ? 1e-6 : 1e-12));
    }
  }
}

TEST_CASE("conv2d results are bit-identical for any thread count", "[nn][conv][threads]") {
  std::mt19937 rng(5);
  for (const ConvCase& k : {ConvCase{"3x3 multi-tile", 32, 32, 3, 3, 60, 80, 1, 1, 1, 1, true},
                            ConvCase{"7x7/2", 3, 32, 7, 7, 96, 128, 2, 3, 1, 1, true},
                            ConvCase{"1x1", 64, 48, 1, 1, 48, 64, 1, 0, 1, 1, true},
                            ConvCase{"depthwise", 16, 16, 3, 3, 40, 40, 1, 1, 1, 16, true},
                            ConvCase{"few outputs", 32, 4, 3, 3, 60, 80, 1, 1, 1, 1, true}}) {
    INFO(k.name);
    const Conv2d<float> conv = random_conv<float>(k, rng);
    Tensor3<float> in(k.c, k.h, k.w);
    fill_uniform(in, rng);
    Workspace<float> ws0;
    Tensor3<float> ref;
    conv.forward(cview(in), ref, ws0);
    for (const int threads : {1, 2, 3}) {
      ThreadPool pool(threads);
      Workspace<float> ws(&pool);
      Tensor3<float> out;
      conv.forward(cview(in), out, ws);
      conv.forward(cview(in), out, ws);  // and again with warm buffers
      REQUIRE(out.size() == ref.size());
      CHECK(std::memcmp(out.data(), ref.data(), sizeof(float) * static_cast<std::size_t>(ref.size())) == 0);
    }
  }
}

TEST_CASE("conv2d reuses its workspace and output once warmed up", "[nn][conv]") {
  std::mt19937 rng(2);
  const Conv2d<float> conv = random_conv<float>({"3x3", 16, 16, 3, 3, 50, 60, 1, 1, 1, 1, true}, rng);
  Tensor3<float> in(16, 50, 60);
  fill_uniform(in, rng);
  Workspace<float> ws;
  Tensor3<float> out;
  conv.forward(cview(in), out, ws);
  const std::size_t after_first = ws.allocations();
  const float* data = out.data();
  CHECK(after_first > 0);
  for (int i = 0; i < 3; ++i) conv.forward(cview(in), out, ws);
  CHECK(ws.allocations() == after_first);
  CHECK(out.data() == data);
}

TEMPLATE_TEST_CASE("Conv2d::forward_pixel_major and forward_accumulate_raw equal forward", "[nn][conv]", float, double) {
  using S = TestType;
  std::mt19937 rng(13);
  Workspace<S> ws;
  const ConvCase k{"1x1", 147, 32, 1, 1, 50, 60, 1, 0, 1, 1, true};  // 3000 pixels: two column tiles
  const Conv2d<S> conv = random_conv<S>(k, rng, Activation::kRelu);
  Tensor3<S> in(k.c, k.h, k.w);
  fill_uniform(in, rng);
  const Index n = k.h * k.w;
  Tensor2<S> rows(n, k.c);  // pixel-major
  for (Index c = 0; c < k.c; ++c)
    for (Index p = 0; p < n; ++p) rows(p, c) = in.data()[c * n + p];
  Tensor3<S> ref, out(k.o, k.h, k.w);
  conv.forward(cview(in), ref, ws);
  conv.forward_pixel_major(rows.data(), n, out.data(), ws);
  CHECK(max_rel_diff(out, to_map(ref)) < kRelTol<S>);
  // forward_accumulate_raw: act(partial + W · in + b), here with the partial sum of a second convolution's channels.
  const Conv2d<S> plain = random_conv<S>(ConvCase{"1x1", 147, 32, 1, 1, 50, 60, 1, 0, 1, 1, true}, rng);
  const Conv2d<S> acc = random_conv<S>(ConvCase{"1x1", 147, 32, 1, 1, 50, 60, 1, 0, 1, 1, true}, rng,
                                       Activation::kTanh);
  Tensor3<S> partial, sum(k.o, k.h, k.w);
  plain.forward(cview(in), partial, ws);
  Tensor3<S> acc_out = partial;
  acc.forward_accumulate_raw(in.data(), n, acc_out.data(), ws);
  const Conv2d<S> acc_plain(acc.weight(), acc.bias(), {});
  acc_plain.forward(cview(in), sum, ws);
  Map3 expect = to_map(sum);
  for (std::size_t i = 0; i < expect.v.size(); ++i)
    expect.v[i] = std::tanh(expect.v[i] + static_cast<double>(partial.data()[i]));
  CHECK(max_rel_diff(acc_out, expect) < kRelTol<S>);
  const Conv2d<S> three = random_conv<S>(ConvCase{"3x3", 4, 4, 3, 3, 5, 5, 1, 1, 1, 1, true}, rng);
  CHECK_THROWS_WITH(three.forward_pixel_major(rows.data(), 25, out.data(), ws), Catch::Contains("only 1×1"));
}

TEST_CASE("conv2d rejects inconsistent shapes and options", "[nn][conv]") {
  Tensor4<float> w(6, 2, 3, 3);
  w.setConstant(0.1f);
  Tensor1<float> b(6);
  b.setZero();
  Workspace<float> ws;
  const Conv2d<float> conv(w, b, {.padding = 1, .groups = 2});
  CHECK(conv.in_channels() == 4);
  Tensor3<float> wrong(3, 5, 5), out;
  wrong.setZero();
  CHECK_THROWS_WITH(conv.forward(cview(wrong), out, ws), Catch::Contains("3 channels") && Catch::Contains("expects 4"));
  CHECK_THROWS_WITH(Conv2d<float>(w, b, {.groups = 4}), Catch::Contains("not divisible by groups"));
  Tensor1<float> b5(5);
  CHECK_THROWS_WITH(Conv2d<float>(w, b5, {}), Catch::Contains("bias has 5 values"));
  CHECK_THROWS_WITH(Conv2d<float>(w, b, {.stride = 0}), Catch::Contains("stride"));
  const Conv2d<float> valid(w, b, {.groups = 2});
  Tensor3<float> tiny(4, 2, 2);
  tiny.setZero();
  CHECK_THROWS_WITH(valid.forward(cview(tiny), out, ws), Catch::Contains("smaller than the kernel"));
}

TEST_CASE("Conv2d::load reads PyTorch-named weights and checks their shapes", "[nn][conv][safetensors]") {
  std::mt19937 rng(9);
  Tensor4<float> w(4, 3, 3, 3);
  fill_uniform(w, rng);
  Tensor1<float> b(4);
  fill_uniform(b, rng);
  SafeTensorsWriter writer;
  writer.add("block.conv.weight", w);
  writer.add("block.conv.bias", b);
  const auto dir = temp_dir("conv_load");
  writer.write(dir / "conv.safetensors");
  const SafeTensors file = SafeTensors::load(dir / "conv.safetensors");
  const auto conv = Conv2d<float>::load(file, "block.conv", {4, 3, 3, 3}, {.padding = 1});
  Tensor3<float> in(3, 5, 6), out;
  fill_uniform(in, rng);
  Workspace<float> ws;
  conv.forward(cview(in), out, ws);
  CHECK(max_rel_diff(out, conv2d_naive(to_map(in), w, &b, 1, 1, 1, 1)) < kRelTol<float>);
  CHECK_THROWS_WITH((Conv2d<float>::load(file, "block.conv", {4, 3, 5, 5}, {})),
                    Catch::Contains("conv.safetensors") && Catch::Contains("'block.conv.weight'") &&
                        Catch::Contains("[4, 3, 3, 3]") && Catch::Contains("expected [4, 3, 5, 5]"));
  CHECK_THROWS_WITH((Conv2d<float>::load(file, "other", {4, 3, 3, 3}, {})), Catch::Contains("no tensor 'other.weight'"));
  std::filesystem::remove_all(dir);
}

// SPDX-License-Identifier: BSD-3-Clause
// nn/ ConvGRU cell against the RAFT equations evaluated naively.
#include <random>

#include <catch2/catch.hpp>

#include "flowslam/nn/convgru.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "reference.hpp"

using namespace flowslam;
using namespace flowslam::nn_test;

namespace {

template <class S>
struct GruWeights {
  Tensor4<S> wz, wr, wq;
  Tensor1<S> bz, br, bq;
  GruWeights(Index hidden, Index input, Index k, std::mt19937& rng) {
    for (auto* w : {&wz, &wr, &wq}) {
      w->resize(hidden, hidden + input, k, k);
      fill_uniform(*w, rng, -0.3, 0.3);
    }
    for (auto* b : {&bz, &br, &bq}) {
      b->resize(hidden);
      fill_uniform(*b, rng, -0.5, 0.5);
    }
  }
  ConvGru<S> gru() const {
    const Conv2dOptions o{.padding = static_cast<int>(wz.dimension(2) / 2)};
    return ConvGru<S>(Conv2d<S>(wz, bz, o), Conv2d<S>(wr, br, o), Conv2d<S>(wq, bq, o));
  }
  /// z = σ(conv_z([h,x])), r = σ(conv_r([h,x])), q = tanh(conv_q([r⊙h, x])), h' = (1−z)h + zq.
  Map3 step_naive(const Map3& h, const Map3& x) const {
    const int p = static_cast<int>(wz.dimension(2) / 2);
    const Map3 hx = concat(h, x);
    Map3 z = conv2d_naive(hx, wz, &bz, 1, p, 1, 1);
    Map3 r = conv2d_naive(hx, wr, &br, 1, p, 1, 1);
    for (double& v : z.v) v = sigmoid(v);
    for (double& v : r.v) v = sigmoid(v);
    Map3 rh = h;
    for (std::size_t i = 0; i < rh.v.size(); ++i) rh.v[i] *= r.v[i];
    Map3 q = conv2d_naive(concat(rh, x), wq, &bq, 1, p, 1, 1);
    for (double& v : q.v) v = std::tanh(v);
    Map3 out = h;
    for (std::size_t i = 0; i < out.v.size(); ++i) out.v[i] = (1 - z.v[i]) * h.v[i] + z.v[i] * q.v[i];
    return out;
  }
};

}  // namespace

TEMPLATE_TEST_CASE("ConvGru::step follows the RAFT ConvGRU equations", "[nn][gru]", float, double) {
  using S = TestType;
  std::mt19937 rng(17);
  for (const Index k : {Index{3}, Index{1}, Index{5}}) {
    INFO("kernel " << k);
    const Index hidden = 8, input = 5, h = 6, w = 7;
    const GruWeights<S> gw(hidden, input, k, rng);
    const ConvGru<S> gru = gw.gru();
    CHECK(gru.hidden_dim() == hidden);
    CHECK(gru.input_dim() == input);
    Tensor3<S> state(hidden, h, w), x(input, h, w);
    fill_uniform(state, rng);
    fill_uniform(x, rng, -2.0, 2.0);
    Map3 ref = to_map(state);
    Workspace<S> ws;
    for (int it = 0; it < 4; ++it) {  // iterate as the update operator does, new input each time
      fill_uniform(x, rng, -2.0, 2.0);
      ref = gw.step_naive(ref, to_map(x));
      gru.step(state, cview(x), ws);
      CHECK(max_abs_diff(state, ref) < (std::is_same_v<S, float> ? 1e-5 : 1e-12));
    }
  }
}

TEST_CASE("ConvGru gates: z ≈ 0 keeps h, z ≈ 1 replaces it by q", "[nn][gru]") {
  std::mt19937 rng(19);
  const Index hidden = 4, input = 3;
  GruWeights<double> gw(hidden, input, 3, rng);
  Tensor3<double> state(hidden, 5, 5), x(input, 5, 5);
  fill_uniform(state, rng);
  fill_uniform(x, rng);
  Workspace<double> ws;
  gw.bz.setConstant(-60.0);  // σ(−60 + small) ≈ 1e-26
  Tensor3<double> h = state;
  gw.gru().step(h, cview(x), ws);
  CHECK(max_abs_diff(h, to_map(state)) < 1e-20);
  gw.bz.setConstant(60.0);   // z ≈ 1: h' = q = tanh(conv_q([r⊙h, x])), and |q| < 1
  h = state;
  gw.gru().step(h, cview(x), ws);
  CHECK(max_abs_diff(h, gw.step_naive(to_map(state), to_map(x))) < 1e-12);
  for (Index i = 0; i < h.size(); ++i) CHECK(std::abs(h.data()[i]) < 1.0);
}

TEST_CASE("ConvGru loads RAFT-named weights and validates its convolutions", "[nn][gru][safetensors]") {
  std::mt19937 rng(23);
  const GruWeights<float> gw(6, 4, 3, rng);
  SafeTensorsWriter writer;
  writer.add("update.gru.convz.weight", gw.wz);
  writer.add("update.gru.convz.bias", gw.bz);
  writer.add("update.gru.convr.weight", gw.wr);
  writer.add("update.gru.convr.bias", gw.br);
  writer.add("update.gru.convq.weight", gw.wq);
  writer.add("update.gru.convq.bias", gw.bq);
  const SafeTensors file = SafeTensors::from_bytes(writer.bytes(), "gru.safetensors");
  const ConvGru<float> loaded = ConvGru<float>::load(file, "update.gru", 6, 4);
  const ConvGru<float> direct = gw.gru();
  Tensor3<float> h1(6, 5, 4), x(4, 5, 4);
  fill_uniform(h1, rng);
  fill_uniform(x, rng);
  Tensor3<float> h2 = h1;
  Workspace<float> ws;
  loaded.step(h1, cview(x), ws);
  direct.step(h2, cview(x), ws);
  CHECK(max_abs_diff(h1, to_map(h2)) == 0.0);
  CHECK_THROWS_WITH(ConvGru<float>::load(file, "update.gru", 6, 5),
                    Catch::Contains("gru.safetensors") && Catch::Contains("'update.gru.convz.weight'"));

  const Conv2dOptions same{.padding = 1};
  const Conv2d<float> z(gw.wz, gw.bz, same), r(gw.wr, gw.br, same);
  CHECK_THROWS_WITH(ConvGru<float>(z, r, Conv2d<float>(gw.wq, gw.bq, {.padding = 0})), Catch::Contains("'same' padding"));
  CHECK_THROWS_WITH((ConvGru<float>(z, r, Conv2d<float>(gw.wq, gw.bq, {.stride = 2, .padding = 1}))),
                    Catch::Contains("stride 1"));
  Tensor3<float> bad(5, 5, 4);
  CHECK_THROWS_WITH(direct.step(bad, cview(x), ws), Catch::Contains("hidden = 6"));
}

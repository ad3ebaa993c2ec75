// SPDX-License-Identifier: BSD-3-Clause
// FlowGRUNet against the PyTorch test vector of models/flow (tools/training/export.py), the stop rule, and errors.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/flow/flow_gru.hpp"
#include "model_files.hpp"

using namespace flowslam;
using flowslam::flow_test::meta;

namespace {

constexpr double kTol = 1e-4;  // the parity tolerance

/// max |a − b| over all elements; the sizes must agree.
double max_abs_diff(const float* a, const std::vector<float>& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < b.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}
std::vector<float> values(const SafeTensors& f, const std::string& name) {
  std::vector<float> v(static_cast<std::size_t>(f.info(name).numel()));
  f.read_into<float>(name, std::span<float>(v));
  return v;
}
template <class T>
void check_close(const T& ours, const SafeTensors& vec, const std::string& name) {
  const std::vector<float> ref = values(vec, name);
  REQUIRE(static_cast<std::size_t>(ours.size()) == ref.size());
  const double e = max_abs_diff(ours.data(), ref);
  INFO(name << ": max abs error " << e);
  CHECK(e <= kTol);
}
/// The test vector's gray input as 8-bit (it holds integers 0..255).
std::vector<std::uint8_t> gray8(const SafeTensors& vec, const std::string& name, int& w, int& h) {
  const SafeTensorInfo& i = vec.info(name);
  REQUIRE(i.shape.size() == 4);
  h = static_cast<int>(i.shape[2]);
  w = static_cast<int>(i.shape[3]);
  const std::vector<float> v = values(vec, name);
  std::vector<std::uint8_t> out(v.size());
  std::size_t not_integer = 0;
  for (std::size_t k = 0; k < v.size(); ++k) {
    not_integer += (v[k] != std::round(v[k]) || v[k] < 0.0f || v[k] > 255.0f) ? 1 : 0;
    out[k] = static_cast<std::uint8_t>(v[k]);
  }
  REQUIRE(not_integer == 0);
  return out;
}

}  // namespace

TEST_CASE("FlowGRUNet reproduces the PyTorch test vector", "[flow][gru][parity]") {
  // FlowGRU-S (16 px cells, 3 levels) and the fine grid (8 px cells: no downsampling, 4 levels).
  const auto model = GENERATE(from_range(flowslam::flow_test::all_models()));
  INFO("model " << model.weights().string());
  FLOWSLAM_REQUIRE_FLOW_MODEL_FILES(files, model);
  const SafeTensors& weights = files.first;
  const SafeTensors& vec = files.second;
  REQUIRE(meta(weights, "step") == meta(vec, "step"));
  const int iters = std::stoi(meta(vec, "iterations"));
  REQUIRE(iters >= 1);
  FlowGRUNet net(weights, flow_test::options_for(model));
  REQUIRE(net.config().scale() == (model.name == "flowgru_s" ? 16 : 8));
  REQUIRE(net.config().droid_matcher() == model.droid);
  int w = 0, h = 0;
  const std::vector<std::uint8_t> im1 = gray8(vec, "input.image1", w, h);
  const std::vector<std::uint8_t> im2 = gray8(vec, "input.image2", w, h);
  const FlowGRUNet::FrameFeatures f1 = net.prepare(GrayImageView(im1.data(), w, h));
  const FlowGRUNet::FrameFeatures f2 = net.prepare(GrayImageView(im2.data(), w, h));
  check_close(f1.fmap, vec, "enc.fmap1");
  check_close(f2.fmap, vec, "enc.fmap2");
  check_close(f1.hidden0, vec, "enc.hidden0");
  check_close(f1.context, vec, "enc.context");

  SECTION("first iteration: volume, lookup, hidden state, delta, log b") {
    net.set_iterations(1, false);
    (void)net.estimate(f1, f2);
    check_close(net.pyramid().level(0), vec, "corr.level0");
    const Index gh = f1.fmap.dimension(1);
    const Index gw = f1.fmap.dimension(2);
    Tensor3<float> coords0(2, gh, gw);
    for (Index y = 0; y < gh; ++y)
      for (Index x = 0; x < gw; ++x) {
        coords0(0, y, x) = static_cast<float>(x);
        coords0(1, y, x) = static_cast<float>(y);
      }
    Tensor3<float> lookup;
    net.pyramid().lookup(cview(coords0), net.config().radius, lookup, nullptr, CorrLookupAlignment::kPixelCentre);
    check_close(lookup, vec, "iter0.lookup");
    const ConstTensorView3<float> hid = net.hidden();
    check_close(hid, vec, "iter0.hidden");
    check_close(net.grid_flow(), vec, "iter0.delta");
    check_close(net.grid_log_b(), vec, "iter0.log_b");
  }
  SECTION("the recorded iteration count: grid and full-resolution flow and confidence") {
    net.set_iterations(iters, false);
    const FlowField out = net.estimate(f1, f2);
    CHECK(out.iterations == iters);
    REQUIRE(out.width == w);
    REQUIRE(out.height == h);
    check_close(net.grid_flow(), vec, "out.flow_grid");
    check_close(net.grid_log_b(), vec, "out.log_b_grid");
    check_close(out.flow, vec, "out.flow");
    check_close(out.confidence, vec, "out.confidence");
  }
  SECTION("the stop rule gives PyTorch's iteration count and flow") {
    const FlowField out = net.estimate(f1, f2);  // default options: stop rule, at most 20
    const std::vector<float> n = values(vec, "stop.iterations");
    CHECK(out.iterations == static_cast<int>(n.at(0)));
    check_close(net.grid_flow(), vec, "stop.flow_grid");
  }
}

TEST_CASE("FlowGRUNet stop rule: mean revision below 0.5 px or 20 iterations", "[flow][gru][stop]") {
  FLOWSLAM_REQUIRE_FLOW_MODEL(files);
  FlowGRUNet net(files.first);
  int w = 0, h = 0;
  const std::vector<std::uint8_t> im1 = gray8(files.second, "input.image1", w, h);
  const std::vector<std::uint8_t> im2 = gray8(files.second, "input.image2", w, h);
  const auto f1 = net.prepare(GrayImageView(im1.data(), w, h));
  const auto f2 = net.prepare(GrayImageView(im2.data(), w, h));

  const FlowField a = net.estimate(f1, f2);
  const std::vector<double> rev = net.revisions();
  REQUIRE(static_cast<int>(rev.size()) == a.iterations);
  REQUIRE(a.iterations >= 1);
  REQUIRE(a.iterations <= 20);
  for (int i = 0; i + 1 < a.iterations; ++i) CHECK(rev[static_cast<std::size_t>(i)] >= 0.5);  // none stopped earlier
  if (a.iterations < 20) CHECK(rev.back() < 0.5);

  // Without the rule, the same first iterations (deterministic) and exactly max_iterations.
  net.set_iterations(a.iterations + 3, false);
  const FlowField b = net.estimate(f1, f2);
  CHECK(b.iterations == a.iterations + 3);
  for (int i = 0; i < a.iterations; ++i) CHECK(net.revisions()[static_cast<std::size_t>(i)] == rev[static_cast<std::size_t>(i)]);
  // A threshold no revision meets runs to the cap; a huge one stops after the first iteration.
  net.set_iterations(20, true, 0.0);
  CHECK(net.estimate(f1, f2).iterations == 20);
  net.set_iterations(20, true, 1e9);
  CHECK(net.estimate(f1, f2).iterations == 1);
  // A frame paired with itself: the flow stays near zero.
  net.set_iterations(20, true);
  const FlowField self = net.estimate(f1, f1);
  double mean = 0.0;
  for (const float v : self.flow) mean += std::abs(v);
  mean /= static_cast<double>(self.flow.size());
  CHECK(mean < 2.0);
  // Flow and confidence are finite, confidence in (0, 1].
  const std::size_t bad = static_cast<std::size_t>(std::count_if(a.confidence.begin(), a.confidence.end(), [](float c) {
    return !std::isfinite(c) || c <= 0.0f || c > 1.0f;
  }));
  CHECK(bad == 0);
}

TEST_CASE("FlowGRUNet rejects bad weights and bad inputs with clear errors", "[flow][gru][errors]") {
  FLOWSLAM_REQUIRE_FLOW_MODEL(files);
  const SafeTensors& good = files.first;
  SECTION("a tensor with the wrong shape is named") {
    SafeTensorsWriter wr;
    for (const std::string& n : good.names()) {
      std::vector<float> v = values(good, n);
      std::vector<Index> shape = good.info(n).shape;
      if (n == "update.menc_corr.weight") {
        shape[1] -= 1;
        v.resize(static_cast<std::size_t>(shape[0] * shape[1]));
      }
      wr.add<float>(n, shape, std::span<const float>(v));
    }
    for (const auto& [k, v] : good.metadata()) wr.set_metadata(k, v);
    const SafeTensors bad = SafeTensors::from_bytes(wr.bytes(), "bad.safetensors");
    try {
      FlowGRUNet net(bad);
      FAIL("no error");
    } catch (const Error& e) {
      CHECK_THAT(e.what(), Catch::Contains("update.menc_corr.weight") && Catch::Contains("expected"));
    }
  }
  SECTION("a missing tensor is named") {
    SafeTensorsWriter wr;
    for (const std::string& n : good.names()) {
      if (n == "update.head2.bias") continue;
      const std::vector<float> v = values(good, n);
      wr.add<float>(n, good.info(n).shape, std::span<const float>(v));
    }
    const SafeTensors bad = SafeTensors::from_bytes(wr.bytes(), "bad.safetensors");
    CHECK_THROWS_WITH(FlowGRUNet(bad), Catch::Contains("update.head2.bias"));
  }
  SECTION("the matcher in the config: DROID's needs its weights, an unknown one is refused") {
    const auto with_matcher = [&](const std::string& matcher) {
      SafeTensorsWriter wr;
      for (const std::string& n : good.names()) {
        const std::vector<float> v = values(good, n);
        wr.add<float>(n, good.info(n).shape, std::span<const float>(v));
      }
      for (const auto& [k, v] : good.metadata())
        wr.set_metadata(k, k == "config" ? "{\"matcher\": \"" + matcher + "\", " + v.substr(v.find('{') + 1) : v);
      return SafeTensors::from_bytes(wr.bytes(), matcher + ".safetensors");
    };
    CHECK_THROWS_WITH(FlowGRUNet(with_matcher("droid_fnet")), Catch::Contains("DROID's feature encoder"));
    CHECK_THROWS_WITH(FlowGRUNet(with_matcher("sift")), Catch::Contains("'matcher' must be"));
    CHECK_FALSE(FlowGRUNet(with_matcher("own")).config().droid_matcher());
  }
  SECTION("a frame size that is not a multiple of 16 px") {
    FlowGRUNet net(good);
    std::vector<std::uint8_t> img(100 * 64, 128);
    CHECK_THROWS_WITH(net.prepare(GrayImageView(img.data(), 100, 64)), Catch::Contains("multiple of 16"));
    const auto a = net.prepare(GrayImageView(img.data(), 96, 64));
    const auto b = net.prepare(GrayImageView(img.data(), 64, 96));
    CHECK_THROWS_AS(net.estimate(a, b), Error);
  }
}

TEST_CASE("FlowGRUNet with a prior network reproduces PyTorch's cascade (flowgru.cascade)", "[flow][gru][parity][prior]") {
  // FlowGRU-S (16 px cells) seeds a fine grid (8 px): models/flow_fine (trained from the null flow; its vector written by
  // `export.py --cascade`) and models/flow_cascade (trained from S's seed; the trainer writes the vector).
  const flow_test::ModelFiles coarse{"flow", "flowgru_s"};
  const flow_test::ModelFiles fine = GENERATE(flow_test::ModelFiles{"flow_fine", "flowgru_s_fine"},
                                              flow_test::ModelFiles{"flow_cascade", "flowgru_s_fine"},
                                              flow_test::ModelFiles{"flow_droid", "flowgru_s_fine_droid", true},
                                              flow_test::ModelFiles{"flow_conf", "flowgru_s_fine"});
  INFO("fine stage " << fine.weights().string());
  const auto vec_path = fine.folder() / (fine.name + "_cascade_testvector.safetensors");
  if (!std::filesystem::exists(coarse.weights()) || !std::filesystem::exists(fine.weights()) ||
      !std::filesystem::exists(vec_path)) {
    WARN("SKIPPED: " << fine.folder().string() << ": the FlowGRU-S / fine exports or the cascade test vector are absent");
    return;
  }
  if (flow_test::droid_fnet_absent(fine)) return;
  const SafeTensors vec = SafeTensors::load(vec_path);
  const SafeTensors coarse_weights = SafeTensors::load(coarse.weights());
  const SafeTensors fine_weights = SafeTensors::load(fine.weights());
  REQUIRE(meta(vec, "prior_step") == meta(coarse_weights, "step"));
  REQUIRE(meta(vec, "step") == meta(fine_weights, "step"));
  auto net = std::make_unique<FlowGRUNet>(fine_weights, flow_test::options_for(fine));
  net->set_prior(std::make_unique<FlowGRUNet>(coarse_weights));
  REQUIRE(net->prior() != nullptr);
  int w = 0, h = 0;
  const std::vector<std::uint8_t> im1 = gray8(vec, "input.image1", w, h);
  const std::vector<std::uint8_t> im2 = gray8(vec, "input.image2", w, h);
  const FlowGRUNet::FrameFeatures f1 = net->prepare(GrayImageView(im1.data(), w, h));
  const FlowGRUNet::FrameFeatures f2 = net->prepare(GrayImageView(im2.data(), w, h));
  REQUIRE(f1.prior != nullptr);
  REQUIRE(f1.prior->fmap.dimension(2) * 2 == f1.fmap.dimension(2));

  SECTION("fixed iterations: the prior's grid flow, then the seeded network's grid and full-resolution outputs") {
    const int iters = std::stoi(meta(vec, "iterations"));
    net->set_iterations(iters, false);
    net->prior()->set_iterations(iters, false);
    const FlowField out = net->estimate(f1, f2);
    CHECK(out.iterations == iters);
    check_close(net->prior()->grid_flow(), vec, "prior.flow_grid");
    check_close(net->grid_flow(), vec, "out.flow_grid");
    check_close(net->grid_log_b(), vec, "out.log_b_grid");
    check_close(out.flow, vec, "out.flow");
  }
  SECTION("the stop rule in both networks") {
    const FlowField out = net->estimate(f1, f2);
    CHECK(net->prior()->iterations() == static_cast<int>(values(vec, "stop.prior_iterations").at(0)));
    CHECK(out.iterations == static_cast<int>(values(vec, "stop.iterations").at(0)));
    check_close(net->grid_flow(), vec, "stop.flow_grid");
  }
  SECTION("the seed matters, and features prepared without the prior are refused") {
    FlowGRUNet plain(fine_weights, flow_test::options_for(fine));
    const FlowField seeded = net->estimate(f1, f2);
    const FlowField unseeded = plain.estimate(plain.prepare(GrayImageView(im1.data(), w, h)),
                                              plain.prepare(GrayImageView(im2.data(), w, h)));
    double diff = 0.0;
    for (std::size_t i = 0; i < seeded.flow.size(); ++i) diff = std::max(diff, double(std::abs(seeded.flow[i] - unseeded.flow[i])));
    CHECK(diff > 1e-3);
    const FlowGRUNet::FrameFeatures g1 = plain.prepare(GrayImageView(im1.data(), w, h));
    CHECK_THROWS_WITH(net->estimate(g1, g1), Catch::Contains("prepared without this network's prior"));
  }
  SECTION("a prior with finer cells than the network is refused") {
    FlowGRUNet s(coarse_weights);
    CHECK_THROWS_WITH(s.set_prior(std::make_unique<FlowGRUNet>(fine_weights, flow_test::options_for(fine))),
                      Catch::Contains("whole multiple"));
  }
}

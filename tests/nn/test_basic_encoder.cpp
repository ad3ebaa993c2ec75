// SPDX-License-Identifier: BSD-3-Clause
// nn/ DROID-SLAM BasicEncoder (fnet, cnet) against the PyTorch test vectors in ../shared/data/weights/droid_encoders.
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/nn/basic_encoder.hpp"
#include "reference.hpp"
#include "support/data.hpp"

using namespace flowslam;
using namespace flowslam::nn_test;

namespace {

/// Test-vector tensor (1, C, H, W) as a (C, H, W) reference map.
Map3 reference(const SafeTensors& tv, const std::string& name) {
  const auto& info = tv.info(name);
  REQUIRE(info.shape.size() == 4);
  Map3 m(info.shape[1], info.shape[2], info.shape[3]);
  std::vector<float> v(m.v.size());
  tv.read_into<float>(name, v);
  for (std::size_t i = 0; i < v.size(); ++i) m.v[i] = v[i];
  return m;
}

std::vector<std::uint8_t> test_image(const SafeTensors& tv) {
  const auto img = tv.tensor<float, 3>("image_rgb_u8", {96, 128, 3});
  std::vector<std::uint8_t> u8(static_cast<std::size_t>(img.size()));
  for (Index i = 0; i < img.size(); ++i) u8[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(img.data()[i]);
  return u8;
}

constexpr double kTol = 1e-4;  // the README's tolerance for a float32 implementation

}  // namespace

TEST_CASE("DROID test image is the documented pattern and normalises like the reference", "[nn][encoder][data]") {
  FLOWSLAM_REQUIRE_DATA(dir, "weights/droid_encoders");
  const SafeTensors tv = SafeTensors::load(dir / "droid_fnet_testvector.safetensors");
  const auto rgb = test_image(tv);
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 128; ++x) {
      const std::uint8_t* p = &rgb[static_cast<std::size_t>((y * 128 + x) * 3)];
      REQUIRE(p[0] == (5 * x + 3 * y) % 256);
      REQUIRE(p[1] == 40 + 160 * ((x / 16 + y / 16) % 2));
      REQUIRE(p[2] == (x * y + 7 * x + 11 * y) % 256);
    }
  Tensor3<float> in;
  droid_normalize_rgb8(rgb.data(), 96, 128, in);
  const double err = max_abs_diff(in, reference(tv, "input"));
  INFO("input max abs error " << err);
  CHECK(err <= 1e-6);
  // Grey replicated into R, G, B normalises each copy with its own channel statistics.
  std::vector<std::uint8_t> gray(96 * 128, 200);
  Tensor3<float> g;
  droid_normalize_gray8(gray.data(), 96, 128, g);
  CHECK(g(0, 5, 5) == Approx((200.0 / 255 - 0.485) / 0.229).epsilon(1e-6));
  CHECK(g(2, 5, 5) == Approx((200.0 / 255 - 0.406) / 0.225).epsilon(1e-6));
}

TEST_CASE("DROID fnet (instance norm) reproduces the PyTorch test vector", "[nn][encoder][data]") {
  FLOWSLAM_REQUIRE_DATA(dir, "weights/droid_encoders");
  const SafeTensors tv = SafeTensors::load(dir / "droid_fnet_testvector.safetensors");
  auto fnet = BasicEncoder<float>::load(dir / "droid_fnet.safetensors", NormKind::kInstance);
  CHECK(fnet.output_dim() == 128);
  const auto rgb = test_image(tv);
  Tensor3<float> in, out;
  droid_normalize_rgb8(rgb.data(), 96, 128, in);
  Workspace<float> ws;
  fnet.forward(cview(in), out, ws);
  REQUIRE(out.dimension(0) == 128);
  REQUIRE(out.dimension(1) == 12);
  REQUIRE(out.dimension(2) == 16);
  const double e_stem = max_abs_diff(fnet.stem(), reference(tv, "intermediate.stem"));
  const double e_l1 = max_abs_diff(fnet.layer1(), reference(tv, "intermediate.layer1"));
  const double e_l2 = max_abs_diff(fnet.layer2(), reference(tv, "intermediate.layer2"));
  const double e_l3 = max_abs_diff(fnet.layer3(), reference(tv, "intermediate.layer3"));
  const double e_out = max_abs_diff(out, reference(tv, "output"));
  INFO("fnet max abs error: stem " << e_stem << ", layer1 " << e_l1 << ", layer2 " << e_l2 << ", layer3 " << e_l3
                                   << ", output " << e_out);
  CHECK(e_stem <= kTol);
  CHECK(e_l1 <= kTol);
  CHECK(e_l2 <= kTol);
  CHECK(e_l3 <= kTol);
  CHECK(e_out <= kTol);

  // Two threads give bit-identical features; a second call on warm buffers allocates nothing in the workspace.
  ThreadPool pool(2);
  Workspace<float> ws2(&pool);
  Tensor3<float> out2;
  fnet.forward(cview(in), out2, ws2);
  const std::size_t warm = ws2.allocations();
  fnet.forward(cview(in), out2, ws2);
  CHECK(ws2.allocations() == warm);
  CHECK(std::memcmp(out.data(), out2.data(), sizeof(float) * static_cast<std::size_t>(out.size())) == 0);
}

TEST_CASE("DROID cnet (no norm) reproduces the PyTorch test vector, net and inp included", "[nn][encoder][data]") {
  FLOWSLAM_REQUIRE_DATA(dir, "weights/droid_encoders");
  const SafeTensors tv = SafeTensors::load(dir / "droid_cnet_testvector.safetensors");
  auto cnet = BasicEncoder<float>::load(dir / "droid_cnet.safetensors", NormKind::kNone);
  CHECK(cnet.output_dim() == 256);
  const auto rgb = test_image(tv);
  Tensor3<float> in, out, net, inp;
  droid_normalize_rgb8(rgb.data(), 96, 128, in);
  Workspace<float> ws;
  cnet.forward(cview(in), out, ws);
  split_context(cview(out), net, inp);
  const double e_stem = max_abs_diff(cnet.stem(), reference(tv, "intermediate.stem"));
  const double e_l1 = max_abs_diff(cnet.layer1(), reference(tv, "intermediate.layer1"));
  const double e_l2 = max_abs_diff(cnet.layer2(), reference(tv, "intermediate.layer2"));
  const double e_l3 = max_abs_diff(cnet.layer3(), reference(tv, "intermediate.layer3"));
  const double e_out = max_abs_diff(out, reference(tv, "output"));
  const double e_net = max_abs_diff(net, reference(tv, "net"));
  const double e_inp = max_abs_diff(inp, reference(tv, "inp"));
  INFO("cnet max abs error: stem " << e_stem << ", layer1 " << e_l1 << ", layer2 " << e_l2 << ", layer3 " << e_l3
                                   << ", output " << e_out << ", net " << e_net << ", inp " << e_inp);
  CHECK(e_stem <= kTol);
  CHECK(e_l1 <= kTol);
  CHECK(e_l2 <= kTol);
  CHECK(e_l3 <= kTol);
  CHECK(e_out <= kTol);
  CHECK(e_net <= kTol);
  CHECK(e_inp <= kTol);
}

TEST_CASE("BasicEncoder::load names the file and tensor of a wrong weight file", "[nn][encoder][data]") {
  FLOWSLAM_REQUIRE_DATA(dir, "weights/droid_encoders");
  // The test vector is a valid safetensors file without encoder weights.
  CHECK_THROWS_WITH(BasicEncoder<float>::load(dir / "droid_fnet_testvector.safetensors", NormKind::kInstance),
                    Catch::Contains("droid_fnet_testvector.safetensors") && Catch::Contains("'conv2.weight'"));
  // A file whose stem has the wrong shape.
  const SafeTensors fnet = SafeTensors::load(dir / "droid_fnet.safetensors");
  SafeTensorsWriter w;
  for (const auto& name : fnet.names()) {
    const auto& info = fnet.info(name);
    std::vector<float> v(static_cast<std::size_t>(info.numel()));
    fnet.read_into<float>(name, v);
    std::vector<Index> shape = info.shape;
    if (name == "conv1.weight") shape = {32, 1, 21, 7};  // same count, wrong shape
    w.add<float>(name, shape, v);
  }
  const SafeTensors bad = SafeTensors::from_bytes(w.bytes(), "reshaped.safetensors");
  CHECK_THROWS_WITH(BasicEncoder<float>::load(bad, NormKind::kInstance),
                    Catch::Contains("reshaped.safetensors") && Catch::Contains("'conv1.weight' has shape [32, 1, 21, 7]"));
}

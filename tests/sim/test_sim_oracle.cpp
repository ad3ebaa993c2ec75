// SPDX-License-Identifier: BSD-3-Clause
// sim::OracleFlow: the generator's exact flow as a FlowEstimator, and the spec read back from a rendering.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <vector>

#include "flowslam/sim/oracle_confidence.hpp"
#include "flowslam/sim/oracle_flow.hpp"
#include "helpers.hpp"
#include "support/temp_dir.hpp"

namespace {

namespace sim = flowslam::sim;
using flowslam::FlowField;
using flowslam::GrayImageView;

GrayImageView view(const cv::Mat& m) { return {m.data, m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step)}; }

/// A stand-in network: the exact flow off by a known amount per axis where it is defined, with a confidence of its own.
class OffsetOracle {
 public:
  using FrameFeatures = sim::OracleFlow::FrameFeatures;
  static constexpr float kOffsetX = 0.5f, kOffsetY = 3.0f, kOwnConfidence = 0.25f;
  explicit OffsetOracle(const sim::SequenceSpec& spec, float offset_y = kOffsetY) : oracle_(spec), offset_y_(offset_y) {}
  FrameFeatures prepare(const GrayImageView& gray) { return oracle_.prepare(gray); }
  FlowField estimate(const FrameFeatures& a, const FrameFeatures& b) {
    FlowField f;
    estimate(a, b, f);
    return f;
  }
  void estimate(const FrameFeatures& a, const FrameFeatures& b, FlowField& out) {
    oracle_.estimate(a, b, out);
    const std::size_t plane = out.plane();
    for (std::size_t k = 0; k < plane; ++k) {
      if (out.confidence[k] == 0.0f) continue;
      out.flow[k] += kOffsetX;
      out.flow[plane + k] += offset_y_;
      out.confidence[k] = out.confidence[plane + k] = kOwnConfidence;
    }
    out.iterations = 7;
  }

 private:
  sim::OracleFlow oracle_;
  float offset_y_;
};
static_assert(flowslam::FlowEstimator<OffsetOracle>);

}  // namespace

TEST_CASE("oracle flow: the exact flow where it is defined, no flow elsewhere, frames out of step throw",
          "[sim][oracle]") {
  // Moving bodies, so that some pixels have no defined flow.
  sim::SequenceSpec spec = simtest::small(sim::sequence_spec("hard_04"), 160, 120);
  spec.frames = 4;
  REQUIRE(spec.scene.dynamic_objects > 0);
  sim::SequenceGenerator generator(spec);
  std::vector<sim::SimFrame> frames;
  for (int i = 0; i < spec.frames; ++i) frames.push_back(generator.render(i));

  sim::OracleFlow oracle(spec, sim::OracleFlowOptions{.check_every = 2});
  std::vector<sim::OracleFlow::FrameFeatures> features;
  for (const auto& f : frames) features.push_back(oracle.prepare(view(f.image)));
  CHECK(oracle.frames_prepared() == spec.frames);

  for (const auto& [i, j] : {std::pair{0, 1}, std::pair{3, 1}, std::pair{0, 3}}) {
    const sim::FlowGt gt = generator.flow(frames[static_cast<std::size_t>(i)], frames[static_cast<std::size_t>(j)]);
    const FlowField field = oracle.estimate(features[static_cast<std::size_t>(i)],
                                            features[static_cast<std::size_t>(j)]);
    REQUIRE(field.width == 160);
    REQUIRE(field.height == 120);
    int valid = 0, invalid = 0, wrong = 0;
    for (int y = 0; y < 120; ++y) {
      for (int x = 0; x < 160; ++x) {
        const flowslam::Vec2f f = field.flow_at(x, y);
        const flowslam::Vec2f c = field.confidence_at(flowslam::Vec2f(static_cast<float>(x), static_cast<float>(y)));
        if (gt.mask.at<std::uint8_t>(y, x) != 0) {
          ++valid;
          const cv::Vec2f g = gt.flow.at<cv::Vec2f>(y, x);
          wrong += (f.x() != g[0] || f.y() != g[1] || c.x() != 1.0f || c.y() != 1.0f) ? 1 : 0;
        } else {
          ++invalid;
          wrong += (f.x() != 1e4f || f.y() != 1e4f || c.x() != 0.0f || c.y() != 0.0f) ? 1 : 0;
        }
      }
    }
    INFO("pair " << i << " -> " << j << ": " << valid << " valid, " << invalid << " invalid pixels");
    CHECK(wrong == 0);
    CHECK(valid > 160 * 120 / 2);
    CHECK(invalid > 0);
  }

  SECTION("a frame shown out of order is refused at the next check") {
    sim::OracleFlow shifted(spec, sim::OracleFlowOptions{.check_every = 1});
    (void)shifted.prepare(view(frames[0].image));
    CHECK_THROWS_WITH(shifted.prepare(view(frames[2].image)), Catch::Contains("does not show frame 1"));
  }
  SECTION("more frames than the sequence has, or another size, are refused") {
    CHECK_THROWS_WITH(oracle.prepare(view(frames[0].image)), Catch::Contains("past the end"));
    sim::OracleFlow fresh(spec);
    const cv::Mat big(240, 320, CV_8U, cv::Scalar(0));
    CHECK_THROWS_WITH(fresh.prepare(view(big)), Catch::Contains("320x240"));
  }
}

TEST_CASE("read_sequence_spec: a rendering's sequence.yaml gives back its spec, other folders give none",
          "[sim][oracle]") {
  const std::filesystem::path tmp = flowslam::testing::fresh_temp_dir("oracle_spec");
  sim::SequenceSpec spec = simtest::small(sim::sequence_spec("easy_02"), 160, 120, 64);
  spec.frames = 2;
  sim::SequenceGenerator generator(spec);
  sim::WriteOptions write_options;
  write_options.depth = false;
  sim::write_sequence(generator, tmp / "easy_02", write_options);

  const auto back = sim::read_sequence_spec(tmp / "easy_02");
  REQUIRE(back.has_value());
  CHECK(back->name == "easy_02");
  CHECK(back->seed == spec.seed);
  CHECK(back->frames == 2);
  CHECK(back->camera.width == 160);
  CHECK(back->camera.fx == Approx(spec.camera.fx));
  CHECK(back->scene.texture_size == 64);
  // The spec renders the same images (what the oracle's own check relies on).
  sim::SequenceGenerator again(*back);
  CHECK(cv::norm(again.render(1).image, generator.render(1).image, cv::NORM_INF) == 0.0);

  CHECK_FALSE(sim::read_sequence_spec(tmp).has_value());
  CHECK_FALSE(sim::read_sequence_spec(tmp / "missing").has_value());
}

TEST_CASE("oracle confidence: the network's flow untouched, the confidence its true error calls for", "[sim][oracle]") {
  using Oracle = sim::OracleConfidence<OffsetOracle>;
  static_assert(flowslam::FlowEstimator<Oracle>);
  // c = exp(-|e|/b0) crosses the paper's 0.3 at 2 px, as FlowGRU's c = exp(-b/b0) does.
  CHECK(std::exp(-2.0f / Oracle::kB0) == Approx(0.3f).epsilon(1e-5));

  sim::SequenceSpec spec = simtest::small(sim::sequence_spec("hard_04"), 160, 120);
  spec.frames = 3;
  sim::SequenceGenerator generator(spec);
  std::vector<sim::SimFrame> frames;
  for (int i = 0; i < spec.frames; ++i) frames.push_back(generator.render(i));
  OffsetOracle reference(spec);  // the same network alone, for its flow
  Oracle oracle(std::make_shared<OffsetOracle>(spec), spec);
  std::vector<Oracle::FrameFeatures> features;
  std::vector<OffsetOracle::FrameFeatures> reference_features;
  for (const auto& f : frames) {
    features.push_back(oracle.prepare(view(f.image)));
    reference_features.push_back(reference.prepare(view(f.image)));
  }
  const FlowField want = reference.estimate(reference_features[0], reference_features[2]);
  FlowField got;
  oracle.estimate(features[0], features[2], got);
  REQUIRE(got.width == 160);
  REQUIRE(got.height == 120);
  CHECK(got.flow == want.flow);
  CHECK(got.iterations == 7);
  const std::size_t plane = got.plane();
  int defined = 0, wrong = 0;
  for (std::size_t k = 0; k < plane; ++k) {
    const bool valid = want.confidence[k] > 0.0f;
    defined += valid ? 1 : 0;
    const float cx = valid ? std::exp(-OffsetOracle::kOffsetX / Oracle::kB0) : 0.0f;
    const float cy = valid ? std::exp(-OffsetOracle::kOffsetY / Oracle::kB0) : 0.0f;
    wrong += (std::abs(got.confidence[k] - cx) > 1e-4f || std::abs(got.confidence[plane + k] - cy) > 1e-4f) ? 1 : 0;
  }
  CHECK(wrong == 0);
  CHECK(defined > 160 * 120 / 2);
  CHECK(defined < 160 * 120);  // moving bodies: some pixels have no exact flow, hence confidence 0
  CHECK_THROWS_AS(Oracle(nullptr, spec), flowslam::Error);

  SECTION("the 'correct' kind: 1 where the error is below FlowAssociation's 2 px, 0 elsewhere") {
    // An error of (0.5, 3) px is wrong everywhere, one of (0.5, 1) px (1.12 px) right wherever the flow is defined.
    Oracle wrong_flow(std::make_shared<OffsetOracle>(spec), spec, sim::OracleConfidenceKind::correct);
    Oracle right_flow(std::make_shared<OffsetOracle>(spec, 1.0f), spec, sim::OracleConfidenceKind::correct);
    std::vector<Oracle::FrameFeatures> fw, fr;
    for (const auto& f : frames) {
      fw.push_back(wrong_flow.prepare(view(f.image)));
      fr.push_back(right_flow.prepare(view(f.image)));
    }
    const FlowField w = wrong_flow.estimate(fw[0], fw[2]);
    CHECK(w.flow == want.flow);
    CHECK(std::all_of(w.confidence.begin(), w.confidence.end(), [](float v) { return v == 0.0f; }));
    const FlowField r = right_flow.estimate(fr[0], fr[2]);
    int mismatched = 0;
    for (std::size_t k = 0; k < 2 * plane; ++k) {
      const float expect = want.confidence[k % plane] > 0.0f ? 1.0f : 0.0f;
      mismatched += r.confidence[k] != expect ? 1 : 0;
    }
    CHECK(mismatched == 0);
  }
}

// SPDX-License-Identifier: BSD-3-Clause
// sim::OracleFlow: the generator's exact flow as a FlowEstimator, and the spec read back from a rendering.
#include <catch2/catch.hpp>

#include <filesystem>

#include "flowslam/sim/oracle_flow.hpp"
#include "helpers.hpp"
#include "support/temp_dir.hpp"

namespace {

namespace sim = flowslam::sim;
using flowslam::FlowField;
using flowslam::GrayImageView;

GrayImageView view(const cv::Mat& m) { return {m.data, m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step)}; }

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

// SPDX-License-Identifier: BSD-3-Clause
// Tests of sim/ sequences: suites, conditions, revisits, dropped frames, the TartanAir writer (read back
// by the io reader), flow statistics, training-pair shards.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <set>

#include <catch2/catch.hpp>

#include "flowslam/io/dataset/tartanair.hpp"
#include "flowslam/io/settings.hpp"
#include "helpers.hpp"
#include "support/temp_dir.hpp"

namespace sim = flowslam::sim;
using flowslam::SE3d;
using flowslam::Vec3d;

namespace {
std::filesystem::path temp_dir(const std::string& name) { return flowslam::testing::fresh_temp_dir("sim_" + name); }
}  // namespace

TEST_CASE("suites: the names of the issue, rates, cameras, unique seeds, unknown names throw", "[sim][suite]") {
  const auto tl = sim::suite("tartan-like");
  const auto fl = sim::suite("fpv-like");
  REQUIRE(tl.size() == 15);
  REQUIRE(fl.size() == 10);
  std::set<std::string> names;
  std::set<std::uint64_t> seeds;
  for (int i = 0; i < 8; ++i) CHECK(tl[static_cast<std::size_t>(i)].name == "easy_0" + std::to_string(i));
  for (int i = 0; i < 7; ++i) CHECK(tl[static_cast<std::size_t>(8 + i)].name == "hard_0" + std::to_string(i));
  for (const auto& s : tl) {
    CHECK(s.fps == 10.0);
    CHECK(s.frames == 300);
    CHECK(s.camera == sim::CameraIntrinsics{});
    names.insert(s.name);
    seeds.insert(s.seed);
  }
  const std::vector<std::string> fpv = {"indoor_forward_easy", "indoor_forward_medium", "indoor_forward_hard",
                                        "indoor_45_easy",      "indoor_45_medium",      "indoor_45_hard",
                                        "outdoor_forward_easy", "outdoor_forward_medium", "outdoor_forward_hard",
                                        "outdoor_45"};
  for (std::size_t i = 0; i < fl.size(); ++i) {
    CHECK(fl[i].name == fpv[i]);
    CHECK(fl[i].fps == 30.0);
    CHECK(fl[i].motion.profile == sim::MotionProfile::racing);
    CHECK((fl[i].name.find("_45") != std::string::npos) == (fl[i].motion.pitch_deg == 45.0));
    names.insert(fl[i].name);
    seeds.insert(fl[i].seed);
  }
  CHECK(names.size() == 25);
  CHECK(seeds.size() == 25);
  // Roles: dynamic objects, illumination change, darkness, repetitive vegetation, dropped frames, revisits.
  CHECK(sim::sequence_spec("easy_04").scene.dynamic_objects > 0);
  CHECK(sim::sequence_spec("easy_07").conditions.illumination_change_frame > 0);
  CHECK(sim::sequence_spec("hard_00").conditions.exposure_gain < 0.2);
  CHECK(sim::sequence_spec("hard_05").scene.repetitive);
  CHECK(sim::sequence_spec("hard_05").scene.kind == sim::SceneKind::forest);
  CHECK(sim::sequence_spec("indoor_45_medium").conditions.drop_count == 3);
  CHECK(sim::sequence_spec("indoor_45_hard").conditions.drop_count == 3);
  CHECK(sim::sequence_spec("indoor_45_easy").conditions.drop_count == 0);
  CHECK(sim::sequence_spec("easy_07").revisit);
  CHECK(sim::sequence_spec("indoor_forward_easy").revisit);
  CHECK_FALSE(sim::sequence_spec("easy_00").revisit);
  for (const auto& s : tl) CHECK(s.motion.profile == (s.name[0] == 'e' ? sim::MotionProfile::smooth : sim::MotionProfile::aggressive));
  CHECK(sim::sequence_spec("easy_00", 5).seed == 5);
  CHECK_THROWS_AS(sim::sequence_spec("easy_99"), flowslam::Error);
  CHECK_THROWS_AS(sim::suite("kitti-like"), flowslam::Error);
}

TEST_CASE("revisit sequences return to their start and look the same way", "[sim][suite]") {
  for (const char* name : {"easy_07", "indoor_forward_easy"}) {
    INFO(name);
    sim::SequenceGenerator gen(simtest::small(sim::sequence_spec(name), 32, 24, 64));
    const SE3d T0 = gen.pose(0);
    double best = 1e9, best_angle = 0;
    for (int i = gen.size() / 2; i < gen.size(); ++i) {
      const double d = (gen.pose(i).translation() - T0.translation()).norm();
      if (d < best) {
        best = d;
        best_angle = (T0.so3().inverse() * gen.pose(i).so3()).log().norm();
      }
    }
    CHECK(best < 1.0);
    CHECK(best_angle < 0.6);
  }
  // A non-revisit sequence stays away from its start in its second half.
  sim::SequenceGenerator gen(simtest::small(sim::sequence_spec("easy_00"), 32, 24, 64));
  double best = 1e9;
  for (int i = gen.size() / 2; i < gen.size(); ++i) best = std::min(best, (gen.pose(i).translation() - gen.pose(0).translation()).norm());
  CHECK(best > 3.0);
}

TEST_CASE("conditions: darkness + noise, abrupt illumination change, motion blur, dropped frames", "[sim][conditions]") {
  auto base = simtest::clean(simtest::small(sim::sequence_spec("easy_00"), 160, 120));
  sim::SequenceGenerator ref(base);
  const sim::SimFrame r = ref.render(50);
  const double ref_mean = cv::mean(r.image)[0];
  {  // Darkness: brightness scales with the gain; noise adds variance; noise is deterministic.
    auto s = base;
    s.conditions.exposure_gain = 0.15;
    s.conditions.read_noise = 3.0;
    s.conditions.shot_noise = 0.5;
    sim::SequenceGenerator g(s), g2(s);
    const sim::SimFrame d = g.render(50);
    CHECK(cv::mean(d.image)[0] == Approx(0.15 * ref_mean).epsilon(0.1));
    CHECK(simtest::mat_hash(d.image) == simtest::mat_hash(g2.render(50).image));
    cv::Mat dark_clean;
    r.image.convertTo(dark_clean, CV_32F, 0.15);
    cv::Mat df;
    d.image.convertTo(df, CV_32F);
    cv::Scalar m, sd;
    cv::meanStdDev(df - dark_clean, m, sd);
    CHECK(sd[0] > 2.5);
    CHECK(sd[0] < 6.0);
    CHECK(cv::norm(d.depth, r.depth, cv::NORM_INF) == 0.0);  // geometry unchanged
  }
  {  // Abrupt illumination change between frames 149 and 150 of easy_07.
    auto s = simtest::small(sim::sequence_spec("easy_07"), 80, 60, 64);
    sim::SequenceGenerator g(s);
    const double m148 = cv::mean(g.render(148).image)[0], m149 = cv::mean(g.render(149).image)[0];
    const double m150 = cv::mean(g.render(150).image)[0];
    CHECK(g.light_state(149) == 0);
    CHECK(g.light_state(150) == 1);
    CHECK(std::abs(m150 - m149) > 5.0 * std::abs(m149 - m148) + 10.0);
  }
  {  // Motion blur: an aggressive move blurs (less gradient energy); depth/pose stay at mid-exposure.
    auto s = simtest::clean(simtest::small(sim::sequence_spec("hard_01"), 160, 120));
    sim::SequenceGenerator sharp(s);
    s.conditions.blur_exposure_s = 0.05;
    s.conditions.blur_subframes = 8;
    sim::SequenceGenerator blurred(s);
    auto energy = [](const cv::Mat& img) {
      cv::Mat gx;
      cv::Sobel(img, gx, CV_32F, 1, 0);
      return cv::norm(gx, cv::NORM_L2SQR);
    };
    const sim::SimFrame a = sharp.render(77), b = blurred.render(77);
    CHECK(energy(b.image) < 0.9 * energy(a.image));
    CHECK(cv::norm(a.depth, b.depth, cv::NORM_INF) == 0.0);
    CHECK((a.T_world_cam.translation() - b.T_world_cam.translation()).norm() == 0.0);
  }
  {  // Dropped frames: delivered frame drop_start is nominal frame drop_start + count.
    sim::SequenceGenerator g(simtest::small(sim::sequence_spec("indoor_45_medium"), 32, 24, 64));
    const auto& c = g.spec().conditions;
    CHECK(g.size() == 300);
    CHECK(g.nominal_index(c.drop_start - 1) == c.drop_start - 1);
    CHECK(g.nominal_index(c.drop_start) == c.drop_start + c.drop_count);
    const double dt_before = g.time(c.drop_start - 1) - g.time(c.drop_start - 2);
    const double dt_gap = g.time(c.drop_start) - g.time(c.drop_start - 1);
    CHECK(dt_before == Approx(1.0 / 30.0));
    CHECK(dt_gap == Approx(4.0 / 30.0));  // 100 ms without a frame
    CHECK(g.stamp_ns(c.drop_start) - g.stamp_ns(c.drop_start - 1) == 133333333);
  }
}

TEST_CASE("a sequence is its name plus its seed: bit-identical images, --frames keeps the prefix", "[sim][determinism]") {
  auto s = simtest::small(sim::sequence_spec("hard_00"), 96, 72, 64);
  sim::SequenceGenerator a(s);
  s.frames = 20;
  sim::SequenceGenerator b(s);
  for (int i : {0, 7, 19}) {
    const sim::SimFrame fa = a.render(i), fb = b.render(i);
    CHECK(simtest::mat_hash(fa.image) == simtest::mat_hash(fb.image));
    CHECK(simtest::mat_hash(fa.depth) == simtest::mat_hash(fb.depth));
  }
  CHECK(b.size() == 20);
}

TEST_CASE("TartanAir writer: files, shapes, NED poses read back by the io reader, ORB-SLAM3 settings", "[sim][writer]") {
  const auto dir = temp_dir("writer");
  auto spec = simtest::small(sim::sequence_spec("easy_04"), 80, 60, 64);
  spec.frames = 3;
  sim::SequenceGenerator gen(spec);
  sim::WriteOptions opt;
  opt.flow = true;
  int calls = 0;
  opt.progress = [&](int d, int t) {
    ++calls;
    CHECK(t == 3);
    CHECK(d == calls);
  };
  sim::write_sequence(gen, dir, opt);
  CHECK(calls == 3);
  for (int i = 0; i < 3; ++i) {
    const std::string n = sim::frame_name(i);
    const cv::Mat img = cv::imread((dir / "image_left" / (n + "_left.png")).string(), cv::IMREAD_UNCHANGED);
    REQUIRE(img.type() == CV_8U);
    CHECK(img.size() == cv::Size(80, 60));
    const cv::Mat d = sim::read_npy(dir / "depth_left" / (n + "_left_depth.npy"));
    CHECK(d.type() == CV_32F);
    CHECK(d.size() == cv::Size(80, 60));
  }
  const cv::Mat f = sim::read_npy(dir / "flow" / "000000_000001_flow.npy");
  const cv::Mat m = sim::read_npy(dir / "flow" / "000000_000001_mask.npy");
  CHECK(f.type() == CV_32FC2);
  CHECK(m.type() == CV_8U);
  CHECK(std::filesystem::exists(dir / "flow" / "000001_000002_flow.npy"));
  CHECK_FALSE(std::filesystem::exists(dir / "flow" / "000002_000003_flow.npy"));
  double mx;
  cv::minMaxLoc(m, nullptr, &mx);
  CHECK(mx == 1.0);
  CHECK(cv::checkRange(f));
  // The io reader gives back T_world_cam and the camera.
  const flowslam::TartanAirDataset ds(dir);
  REQUIRE(ds.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& fr = ds.frames()[i];
    REQUIRE(fr.T_world_cam.has_value());
    CHECK((fr.T_world_cam->translation() - gen.pose(static_cast<int>(i)).translation()).norm() < 1e-9);
    CHECK((fr.T_world_cam->rotation_matrix() - gen.pose(static_cast<int>(i)).rotation_matrix()).norm() < 1e-9);
  }
  const flowslam::Settings st = flowslam::read_settings(dir / "sequence.yaml");
  CHECK(st.camera.fx == Approx(spec.camera.fx));
  CHECK(st.camera.cy == Approx(spec.camera.cy));
  CHECK(st.camera.width == 80);
  CHECK(st.camera.fps == 10.0);
  // Gravity: the NED file's z axis is down (the world's y is down, scene z up).
  const Vec3d up_world = sim::SequenceGenerator::T_world_scene().so3() * Vec3d(0, 0, 1);
  CHECK((up_world - Vec3d(0, -1, 0)).norm() < 1e-12);
}

TEST_CASE("TartanAir writer: flow_gt/kK KITTI PNGs decode to the generator's flow at 1/64 px", "[sim][writer]") {
  const auto dir = temp_dir("writer_flow_gt");
  auto spec = simtest::small(sim::sequence_spec("easy_00"), 80, 60, 64);
  spec.frames = 6;
  sim::SequenceGenerator gen(spec);
  sim::WriteOptions opt;
  opt.depth = false;
  opt.flow_gt_ks = {1, 4};  // pairs from every 4th frame: k = 1: 0→1, 4→5; k = 4: 0→4 (4→8 is past the end)
  sim::write_sequence(gen, dir, opt);
  CHECK(std::filesystem::exists(dir / "flow_gt" / "k1" / "000000_000001.png"));
  CHECK(std::filesystem::exists(dir / "flow_gt" / "k1" / "000004_000005.png"));
  CHECK_FALSE(std::filesystem::exists(dir / "flow_gt" / "k1" / "000001_000002.png"));
  CHECK_FALSE(std::filesystem::exists(dir / "flow_gt" / "k4" / "000004_000008.png"));
  const cv::Mat png = cv::imread((dir / "flow_gt" / "k4" / "000000_000004.png").string(), cv::IMREAD_UNCHANGED);
  REQUIRE(png.type() == CV_16UC3);
  REQUIRE(png.size() == cv::Size(80, 60));
  const sim::FlowGt gt = gen.flow(0, 4);
  int valid = 0;
  double max_err = 0.0, max_flow = 0.0;
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) {
      const cv::Vec3w p = png.at<cv::Vec3w>(y, x);  // OpenCV's order: valid, v, u
      const bool ok = gt.mask.at<std::uint8_t>(y, x) != 0;
      CHECK((p[0] == 1) == ok);
      if (!ok) {
        CHECK(p == cv::Vec3w(0, 0, 0));
        continue;
      }
      ++valid;
      const cv::Vec2f f = gt.flow.at<cv::Vec2f>(y, x);
      max_err = std::max({max_err, std::abs((p[2] - 32768.0) / 64.0 - f[0]), std::abs((p[1] - 32768.0) / 64.0 - f[1])});
      max_flow = std::max(max_flow, static_cast<double>(std::hypot(f[0], f[1])));
    }
  CHECK(valid > 1000);
  CHECK(max_flow > 1.0);  // the pair moves: the check is not about zeros
  CHECK(max_err <= 0.5 / 64.0 + 1e-6);
}

TEST_CASE("flow statistics: exact percentiles and tail fractions, suites ordered by flow size", "[sim][stats]") {
  sim::FlowStatsAccumulator acc;
  sim::FlowGt gt{cv::Mat(10, 100, CV_32FC2), cv::Mat(10, 100, CV_8U, cv::Scalar(1))};
  for (int v = 0; v < 10; ++v)
    for (int u = 0; u < 100; ++u) gt.flow.at<cv::Vec2f>(v, u) = cv::Vec2f(0.6f * (u + 0.5f), 0.8f * (u + 0.5f));  // |f| = u + 0.5
  gt.mask.at<std::uint8_t>(0, 0) = 0;
  acc.add(gt);
  const sim::FlowStats s = acc.stats();
  CHECK(s.valid_pixels == 999);
  CHECK(s.p50 == Approx(50.5).margin(0.04));
  CHECK(s.p95 == Approx(95.5).margin(0.04));
  CHECK(s.frac_above[0] == Approx(950.0 / 999.0));  // > 5 px: u ≥ 5
  CHECK(s.frac_above[4] == Approx(200.0 / 999.0));  // > 80 px: u ≥ 80
  // Real suites (small images, few pairs): fpv-like > tartan-like hard > tartan-like easy in median flow
  // (flow scales with the focal length, so compare at one resolution).
  auto p50 = [](const char* name) {
    sim::SequenceGenerator g(simtest::small(sim::sequence_spec(name), 160, 120, 64));
    return sim::flow_statistics(g, 60, 1).p50;
  };
  const double easy = p50("easy_00"), hard = p50("hard_01"), fpv = p50("indoor_45_medium");
  INFO("p50 easy " << easy << " hard " << hard << " fpv " << fpv);
  CHECK(easy < hard);
  CHECK(hard < fpv);
}

TEST_CASE("training pairs: homography, layered and scene crops have correct flow, shards are written", "[sim][training]") {
  sim::TrainingPairOptions o;
  o.crop_width = 96;
  o.crop_height = 64;
  o.texture_size = 64;
  o.pairs = 6;
  o.pairs_per_shard = 4;
  o.seed = 11;
  sim::TrainingPairGenerator g(o);
  std::set<int> sources;
  for (int k = 0; k < 40 && sources.size() < 3; ++k) {
    const sim::TrainingPair p = g.pair(k);
    if (sources.count(p.source)) continue;
    sources.insert(p.source);
    INFO("source " << p.source);
    REQUIRE(p.image1.size() == cv::Size(96, 64));
    REQUIRE(p.flow.type() == CV_32FC2);
    const double valid = cv::mean(p.mask)[0];
    CHECK(valid > 0.2);
    const double mae = simtest::masked_mae(p.image1, simtest::warp_back(p.image2, p.flow), p.mask);
    CHECK(mae < (p.source == 2 ? 8.0 : 4.0));  // layered: anti-aliasing-free layer edges cost a few levels
    const sim::TrainingPair again = g.pair(k);
    CHECK(simtest::mat_hash(again.image2) == simtest::mat_hash(p.image2));
  }
  CHECK(sources.size() == 3);
  const auto dir = temp_dir("shards");
  sim::write_training_shards(dir, o);
  CHECK(std::filesystem::file_size(dir / "shard_00000_image1.npy") == 128 + 4 * 96 * 64);
  CHECK(std::filesystem::exists(dir / "shard_00001_flow.npy"));
  CHECK_FALSE(std::filesystem::exists(dir / "shard_00002_flow.npy"));
  std::ifstream idx(dir / "index.txt");
  std::string name;
  int n = 0, total = 0;
  while (idx >> name >> n) total += n;
  CHECK(total == 6);
}

TEST_CASE("training pairs with photographs as textures: the flow stays exact, the textures change, none: unchanged",
          "[sim][training]") {
  sim::TrainingPairOptions o;
  o.crop_width = 96;
  o.crop_height = 64;
  o.texture_size = 64;
  o.seed = 11;
  sim::TrainingPairGenerator plain(o);
  // Two "photographs": smoothed noise at two scales (a file-free stand-in for load_texture_folder's images).
  for (const double sigma : {1.5, 4.0}) {
    cv::Mat photo(64, 64, CV_32F);
    cv::randu(photo, 0.0f, 1.0f);
    cv::GaussianBlur(photo, photo, cv::Size(0, 0), sigma);
    cv::normalize(photo, photo, 0.0, 1.0, cv::NORM_MINMAX);
    o.image_textures.push_back(photo);
  }
  o.image_texture_fraction = 1.0;
  sim::TrainingPairGenerator with_photos(o);
  std::set<int> sources;
  int changed = 0;
  for (int k = 0; k < 40 && sources.size() < 3; ++k) {
    const sim::TrainingPair p = with_photos.pair(k);
    if (sources.count(p.source)) continue;
    sources.insert(p.source);
    INFO("source " << p.source);
    const double mae = simtest::masked_mae(p.image1, simtest::warp_back(p.image2, p.flow), p.mask);
    CHECK(mae < (p.source == 2 ? 8.0 : 4.0));
    changed += simtest::mat_hash(p.image1) != simtest::mat_hash(plain.pair(k).image1) ? 1 : 0;
  }
  CHECK(sources.size() == 3);
  CHECK(changed >= 2);  // homography and layered pairs are textured by a photograph every time
  // Without photographs the options' new field changes nothing.
  sim::TrainingPairOptions none = o;
  none.image_textures.clear();
  sim::TrainingPairGenerator again(none);
  for (int k = 0; k < 6; ++k) CHECK(simtest::mat_hash(again.pair(k).image2) == simtest::mat_hash(plain.pair(k).image2));
}

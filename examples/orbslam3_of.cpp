// SPDX-License-Identifier: BSD-3-Clause
// orbslam3_of: ORB-SLAM3-OF, learned association, on a dataset folder; prints the tracked frames and the ATE.
//
// usage: orbslam3_of DATASET [FLOW_WEIGHTS]   (TartanAir, EuRoC, TUM, KITTI, UZH-FPV or an image folder)
// examples/orbslam3_mono.cpp, orbslam3_of.cpp and orbslam3_of_u.cpp are this same program: only `Preset` differs.
#include <cstdio>
#include <exception>
#include <memory>

#include "flowslam/io/camera_factory.hpp"
#include "flowslam/io/dataset/open_dataset.hpp"
#include "flowslam/pipeline/presets.hpp"
#include "flowslam/pipeline/runner.hpp"
#include "preset_frontend.hpp"

using Preset = flowslam::OrbSlam3OF;  // the only line that differs between the three examples

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s DATASET [FLOW_WEIGHTS]\n", argv[0]);
    return 2;
  }
  try {
    const auto dataset = flowslam::open_dataset(argv[1]);
    const flowslam::CameraCalibration& calib = dataset.camera();
    auto vocabulary = std::make_shared<const flowslam::Vocabulary>(
        flowslam::Vocabulary::load_binary(FLOWSLAM_EXAMPLE_VOCABULARY));
    Preset slam(flowslam::make_camera(calib), vocabulary, flowslam_examples::make_config<Preset>(calib.fps),
                flowslam_examples::make_frontend<Preset>(argc > 2 ? argv[2] : FLOWSLAM_EXAMPLE_FLOW_WEIGHTS), {}, {},
                cv::Size(calib.width, calib.height));
    const flowslam::RunSummary s = flowslam::run_sequence(slam, dataset);
    std::printf("%s: tracked %zu of %zu frames (initialized at frame %lld), %zu keyframes, %zu map points\n",
                dataset.name().c_str(), s.tracked_frames, s.frames, s.init_frame ? static_cast<long long>(*s.init_frame) : -1LL,
                s.keyframes, s.map_points);
    if (s.ate) {
      std::printf("ATE_T %.4f m (Sim(3)-aligned, %zu frames), ATE_R %.3f deg\n", s.ate->ate_t.rmse, s.ate->n_matched,
                  s.ate->ate_r_deg.rmse);
    }
    std::printf("%.1f ms per frame (image loading + tracking)\n", s.mean_ms_per_frame);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[0], e.what());
    return 1;
  }
  return 0;
}

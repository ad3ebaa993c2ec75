// SPDX-License-Identifier: BSD-3-Clause
// Examples: the frontend and settings each preset is built with, so that the example programs differ only in a type.
#pragma once

#include <filesystem>
#include <memory>

#include "flowslam/pipeline/presets.hpp"

namespace flowslam_examples {

template <class S>
struct PresetParts;
template <class F, class W, class B>
struct PresetParts<flowslam::Slam<F, W, B>> {
  using Frontend = F;
};

/// OrbMatching with ORB-SLAM3's defaults; FlowAssociation<FlowGRUNet> with the network loaded from `weights`.
template <class S>
typename PresetParts<S>::Frontend make_frontend(const std::filesystem::path& weights) {
  using Frontend = typename PresetParts<S>::Frontend;
  if constexpr (Frontend::kLearnedAssociation) {
    return Frontend(std::make_shared<flowslam::FlowGRUNet>(weights));
  } else {
    (void)weights;
    return Frontend{};
  }
}

/// ORB-SLAM3's settings, with the paper's 7-inlier tracking threshold for the flow variants.
template <class S>
flowslam::SlamConfig make_config(double fps) {
  flowslam::SlamConfig config =
      PresetParts<S>::Frontend::kLearnedAssociation ? flowslam::flow_variant_config() : flowslam::SlamConfig{};
  config.fps = fps;
  return config;
}

}  // namespace flowslam_examples

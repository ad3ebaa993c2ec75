// SPDX-License-Identifier: BSD-3-Clause
// flowslam/pipeline: what tracking and local mapping share — camera, vocabulary, policies, the atlas of maps.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

#include "flowslam/features/vocabulary.hpp"
#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/map/map.hpp"
#include "flowslam/pipeline/config.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Shared state of one Slam instance. `mutex` guards the maps (ORB-SLAM3's map update mutex, coarse-grained):
/// tracking holds it for a frame's map work, local mapping for each of its steps except the BA solve.
template <class Frontend, class Weighting, class Backend>
struct SlamContext {
  AnyCamera camera;
  std::shared_ptr<const Vocabulary> vocabulary;
  SlamConfig config;
  Frontend frontend;
  Weighting weighting;
  Backend backend;
  std::vector<std::unique_ptr<Map>> maps;  ///< the atlas: the active map is the last
  mutable std::mutex mutex;

  SlamContext(AnyCamera cam, std::shared_ptr<const Vocabulary> voc, SlamConfig cfg, Frontend f, Weighting w, Backend b)
      : camera(std::move(cam)), vocabulary(std::move(voc)), config(cfg), frontend(std::move(f)), weighting(std::move(w)),
        backend(std::move(b)) {
    maps.push_back(std::make_unique<Map>(0));
  }
  [[nodiscard]] Map& map() { return *maps.back(); }
  [[nodiscard]] const Map& map() const { return *maps.back(); }
  [[nodiscard]] int map_index() const { return static_cast<int>(maps.size()) - 1; }
  [[nodiscard]] const ScaleLevels& levels() const { return frontend.levels(); }
};

FLOWSLAM_END_NAMESPACE

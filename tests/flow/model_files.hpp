// SPDX-License-Identifier: BSD-3-Clause
// Test support for flow/: the committed FlowGRU weights and parity test vector (read at test time, never hard-coded).
#pragma once

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/flow/flow_gru.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "support/data.hpp"

namespace flowslam::flow_test {

/// A committed FlowGRU export: models/<dir>/<name>.safetensors and <name>_testvector.safetensors.
struct ModelFiles {
  std::string dir = "flow";        ///< FlowGRU-S, the default network
  std::string name = "flowgru_s";
  bool droid = false;              ///< matches with DROID's fnet (read from the shared data, see droid_fnet())
  [[nodiscard]] std::filesystem::path folder() const {
    return std::filesystem::path(FLOWSLAM_SOURCE_DIR) / "models" / dir;
  }
  [[nodiscard]] std::filesystem::path weights() const { return folder() / (name + ".safetensors"); }
  [[nodiscard]] std::filesystem::path test_vector() const { return folder() / (name + "_testvector.safetensors"); }
};
/// DROID's feature encoder in the shared data (../shared/data/weights/droid_encoders, or under $FLOWSLAM_DATA).
inline std::filesystem::path droid_fnet() {
  return ::flowslam::testing::data_root() / "weights" / "droid_encoders" / "droid_fnet.safetensors";
}
/// True (after a Catch2 WARN naming the file) when `m` needs DROID's encoder and the shared data lacks it.
inline bool droid_fnet_absent(const ModelFiles& m) {
  if (!m.droid || std::filesystem::exists(droid_fnet())) return false;
  WARN("SKIPPED: " << m.name << " needs DROID's encoder " << droid_fnet().string() << ", which is absent");
  return true;
}
/// The options a model's network needs: DROID's encoder for a `droid` model.
inline FlowGRUOptions options_for(const ModelFiles& m) {
  FlowGRUOptions o;
  if (m.droid) o.droid_fnet = droid_fnet();
  return o;
}

/// Every committed export the parity tests cover: FlowGRU-S, the fine-grid variant (models/flow_fine), the fine grid
/// trained from S's seed (models/flow_cascade), the fine grid matching with DROID's features (models/flow_droid), and
/// S and the trained fine stage with the confidence readout fitted to the association (models/flow_conf).
inline const std::vector<ModelFiles>& all_models() {
  static const std::vector<ModelFiles> m{{"flow", "flowgru_s"},
                                         {"flow_fine", "flowgru_s_fine"},
                                         {"flow_cascade", "flowgru_s_fine"},
                                         {"flow_droid", "flowgru_s_fine_droid", true},
                                         {"flow_conf", "flowgru_s"},
                                         {"flow_conf", "flowgru_s_fine"}};
  return m;
}

inline std::filesystem::path model_dir() { return ModelFiles{}.folder(); }

inline std::string meta(const SafeTensors& f, const std::string& key) {
  for (const auto& [k, v] : f.metadata())
    if (k == key) return v;
  return {};
}

/// The weights and the test vector of the same export. The trainer re-exports both files every 20 min (two renames),
/// so a read that catches them between the two is retried until their `step` metadata agree.
inline std::optional<std::pair<SafeTensors, SafeTensors>> load_model_files(const ModelFiles& m = {}) {
  const auto w = m.weights();
  const auto t = m.test_vector();
  if (!std::filesystem::exists(w) || !std::filesystem::exists(t)) return std::nullopt;
  for (int attempt = 0;; ++attempt) {
    SafeTensors weights = SafeTensors::load(w);
    SafeTensors vec = SafeTensors::load(t);
    if (meta(weights, "step") == meta(vec, "step") || attempt == 10) return std::make_pair(std::move(weights), std::move(vec));
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
}

}  // namespace flowslam::flow_test

/// Skips the test case with a clear message when the export `model` (a ModelFiles) is absent; else binds `var`.
#define FLOWSLAM_REQUIRE_FLOW_MODEL_FILES(var, model)                                                        \
  auto var##_opt = ::flowslam::flow_test::load_model_files(model);                                           \
  if (!var##_opt) {                                                                                          \
    WARN("SKIPPED: " << (model).folder().string() << " has no " << (model).name << ".safetensors / "         \
                     << (model).name << "_testvector.safetensors");                                          \
    return;                                                                                                  \
  }                                                                                                          \
  if (::flowslam::flow_test::droid_fnet_absent(model)) return;                                                \
  auto& var = *var##_opt

/// The same for the default network (models/flow/flowgru_s).
#define FLOWSLAM_REQUIRE_FLOW_MODEL(var) FLOWSLAM_REQUIRE_FLOW_MODEL_FILES(var, ::flowslam::flow_test::ModelFiles{})

// SPDX-License-Identifier: BSD-3-Clause
// Test support for flow/: the committed FlowGRU weights and parity test vector (read at test time, never hard-coded).
#pragma once

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <utility>

#include <catch2/catch.hpp>

#include "flowslam/nn/safetensors.hpp"

namespace flowslam::flow_test {

inline std::filesystem::path model_dir() { return std::filesystem::path(FLOWSLAM_SOURCE_DIR) / "models" / "flow"; }

inline std::string meta(const SafeTensors& f, const std::string& key) {
  for (const auto& [k, v] : f.metadata())
    if (k == key) return v;
  return {};
}

/// The weights and the test vector of the same export. The trainer re-exports both files every 20 min (two renames),
/// so a read that catches them between the two is retried until their `step` metadata agree.
inline std::optional<std::pair<SafeTensors, SafeTensors>> load_model_files() {
  const auto w = model_dir() / "flowgru_s.safetensors";
  const auto t = model_dir() / "flowgru_s_testvector.safetensors";
  if (!std::filesystem::exists(w) || !std::filesystem::exists(t)) return std::nullopt;
  for (int attempt = 0;; ++attempt) {
    SafeTensors weights = SafeTensors::load(w);
    SafeTensors vec = SafeTensors::load(t);
    if (meta(weights, "step") == meta(vec, "step") || attempt == 10) return std::make_pair(std::move(weights), std::move(vec));
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
}

}  // namespace flowslam::flow_test

/// Skips the test case with a clear message when models/flow/ lacks the FlowGRU files; else binds `var`.
#define FLOWSLAM_REQUIRE_FLOW_MODEL(var)                                                                     \
  auto var##_opt = ::flowslam::flow_test::load_model_files();                                                \
  if (!var##_opt) {                                                                                          \
    WARN("SKIPPED: " << ::flowslam::flow_test::model_dir().string()                                          \
                     << " has no flowgru_s.safetensors / flowgru_s_testvector.safetensors");                 \
    return;                                                                                                  \
  }                                                                                                          \
  auto& var = *var##_opt

// SPDX-License-Identifier: BSD-3-Clause
// Test support: convenient read-only access to reference-value JSON files, over flowslam's own parser.
#pragma once

#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "flowslam/core/detail/json.hpp"

namespace flowslam::testing {

/// A view of a parsed JSON value (core/detail/json.hpp) that throws on a missing key or a wrong type, so a test
/// fails loudly when a reference file changes shape.
class Json {
 public:
  using Value = flowslam::detail::JsonValue;

  Json(std::shared_ptr<const Value> root, const Value* v) : root_(std::move(root)), v_(v) {}

  [[nodiscard]] bool is_object() const { return v_->kind == Value::Kind::kObject; }
  [[nodiscard]] bool has(const std::string& key) const { return is_object() && v_->find(key) != nullptr; }
  [[nodiscard]] Json operator[](const std::string& key) const {
    const Value* child = is_object() ? v_->find(key) : nullptr;
    if (child == nullptr) throw std::runtime_error("json: no key '" + key + "'");
    return {root_, child};
  }
  [[nodiscard]] double num() const {
    if (v_->kind != Value::Kind::kNumber) throw std::runtime_error("json: not a number");
    return v_->number;
  }
  [[nodiscard]] const std::string& str() const {
    if (v_->kind != Value::Kind::kString) throw std::runtime_error("json: not a string");
    return v_->string;
  }
  [[nodiscard]] std::vector<Json> items() const {
    std::vector<Json> out;
    for (const Value& e : v_->array) out.emplace_back(root_, &e);
    return out;
  }
  [[nodiscard]] std::vector<std::pair<std::string, Json>> members() const {
    std::vector<std::pair<std::string, Json>> out;
    for (const auto& [k, e] : v_->object) out.emplace_back(k, Json(root_, &e));
    return out;
  }

 private:
  std::shared_ptr<const Value> root_;
  const Value* v_;
};

inline Json parse_json(const std::string& text) {
  try {
    auto root = std::make_shared<const flowslam::detail::JsonValue>(flowslam::detail::JsonParser(text).parse_document());
    const auto* v = root.get();
    return {std::move(root), v};
  } catch (const flowslam::detail::JsonError& e) {
    throw std::runtime_error(e.message);
  }
}

inline Json read_json_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_json(ss.str());
}

}  // namespace flowslam::testing

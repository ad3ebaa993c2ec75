// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn: a validating reader (and a small writer) for safetensors weight files.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/core/detail/json.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// @file
/// The safetensors format (huggingface/safetensors, "Format" in its README): an 8-byte little-endian unsigned
/// header length N, N bytes of UTF-8 JSON, then the data section. The JSON object maps each tensor name to
/// `{"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}` (byte offsets relative to the data section,
/// C-order, little-endian) plus an optional `"__metadata__"` string→string map.
///
/// `SafeTensors::load` validates everything before any tensor is used: the header length against the file size, the
/// JSON, each entry's keys and types, the dtype, that `end − begin` equals the shape's element count times the dtype
/// size, that every range lies inside the file (else the file is truncated), and that the ranges tile the data
/// section without overlap or gap (what the reference implementation requires). Every error is a flowslam::Error
/// whose message starts with the file path and names the tensor.
///
/// Reading converts to the requested scalar: F64, F32, F16 (IEEE half), BF16, BOOL and the integer dtypes are
/// converted; F8 types are refused with a clear error.

/// One tensor's header entry.
struct SafeTensorInfo {
  std::string name;
  std::string dtype;          ///< as in the file: "F32", "F16", "BF16", "U8", ...
  std::vector<Index> shape;   ///< row-major (C-order) dimensions
  std::uint64_t begin = 0;    ///< byte range [begin, end) in the data section
  std::uint64_t end = 0;
  [[nodiscard]] Index numel() const {
    Index n = 1;
    for (const Index d : shape) n *= d;
    return n;
  }
};

namespace detail {

/// Bytes per element of a safetensors dtype, 0 when the name is not one of the format's dtypes.
[[nodiscard]] inline std::size_t safetensors_dtype_size(std::string_view d) {
  if (d == "F64" || d == "I64" || d == "U64") return 8;
  if (d == "F32" || d == "I32" || d == "U32") return 4;
  if (d == "F16" || d == "BF16" || d == "I16" || d == "U16") return 2;
  if (d == "U8" || d == "I8" || d == "BOOL" || d == "F8_E4M3" || d == "F8_E5M2") return 1;
  return 0;
}

/// IEEE 754 binary16 → binary32, exact (subnormals, infinities and NaN included).
[[nodiscard]] inline float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  std::uint32_t exp = (h >> 10) & 0x1Fu;
  std::uint32_t mant = h & 0x3FFu;
  std::uint32_t bits = 0;
  if (exp == 0x1F) {
    bits = sign | 0x7F800000u | (mant << 13);
  } else if (exp != 0) {
    bits = sign | ((exp + 112u) << 23) | (mant << 13);
  } else if (mant != 0) {  // subnormal: normalise
    exp = 113;
    while ((mant & 0x400u) == 0) {
      mant <<= 1;
      --exp;
    }
    bits = sign | (exp << 23) | ((mant & 0x3FFu) << 13);
  } else {
    bits = sign;
  }
  return std::bit_cast<float>(bits);
}

/// bfloat16 → binary32 (the upper half of the float's bits).
[[nodiscard]] inline float bfloat16_to_float(std::uint16_t b) {
  return std::bit_cast<float>(static_cast<std::uint32_t>(b) << 16);
}

template <class T>
[[nodiscard]] inline T load_le(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  if constexpr (std::endian::native == std::endian::big && sizeof(T) > 1) {
    auto bytes = std::bit_cast<std::array<unsigned char, sizeof(T)>>(v);
    std::reverse(bytes.begin(), bytes.end());
    v = std::bit_cast<T>(bytes);
  }
  return v;
}

template <class T>
inline void store_le(unsigned char* p, T v) {
  if constexpr (std::endian::native == std::endian::big && sizeof(T) > 1) {
    auto bytes = std::bit_cast<std::array<unsigned char, sizeof(T)>>(v);
    std::reverse(bytes.begin(), bytes.end());
    v = std::bit_cast<T>(bytes);
  }
  std::memcpy(p, &v, sizeof(T));
}

inline std::string shape_text(std::span<const Index> shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

inline void json_escape_to(std::string& out, std::string_view s) {
  out += '"';
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          static constexpr char kHex[] = "0123456789abcdef";
          out += "\\u00";
          out += kHex[(c >> 4) & 0xF];
          out += kHex[c & 0xF];
        } else {
          out += c;
        }
    }
  }
  out += '"';
}

}  // namespace detail

/// A safetensors file read into memory and validated. Tensors are converted on request.
class SafeTensors {
 public:
  /// The safetensors limit on the header size (100 MB), also a guard against reading garbage as a length.
  static constexpr std::uint64_t kMaxHeaderBytes = 100'000'000;

  /// Reads and validates `path`; throws flowslam::Error naming the file (and the tensor) on any defect.
  [[nodiscard]] static SafeTensors load(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(path.string() + ": cannot open safetensors file");
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    in.seekg(0, std::ios::beg);
    std::vector<unsigned char> bytes(static_cast<std::size_t>(std::max<std::streamoff>(size, 0)));
    if (!bytes.empty() && !in.read(reinterpret_cast<char*>(bytes.data()), size))
      throw Error(path.string() + ": cannot read safetensors file");
    return from_bytes(std::move(bytes), path.string());
  }

  /// Validates an in-memory file; `source` names it in error messages.
  [[nodiscard]] static SafeTensors from_bytes(std::vector<unsigned char> bytes, std::string source) {
    SafeTensors st;
    st.source_ = std::move(source);
    st.bytes_ = std::move(bytes);
    st.parse();
    return st;
  }

  /// The path (or source name) given at load.
  [[nodiscard]] const std::string& source() const noexcept { return source_; }
  [[nodiscard]] bool contains(std::string_view name) const noexcept { return find(name) != nullptr; }
  /// Tensor names in header order.
  [[nodiscard]] std::vector<std::string> names() const {
    std::vector<std::string> n;
    n.reserve(tensors_.size());
    for (const auto& t : tensors_) n.push_back(t.name);
    return n;
  }
  [[nodiscard]] std::size_t size() const noexcept { return tensors_.size(); }
  /// The `__metadata__` map (key, value) in file order.
  [[nodiscard]] const std::vector<std::pair<std::string, std::string>>& metadata() const noexcept { return metadata_; }

  /// The header entry of `name`; throws if absent.
  [[nodiscard]] const SafeTensorInfo& info(std::string_view name) const {
    const SafeTensorInfo* t = find(name);
    if (t == nullptr) throw Error(source_ + ": no tensor '" + std::string(name) + "' (the file has " +
                                  std::to_string(tensors_.size()) + " tensors)");
    return *t;
  }

  /// Throws unless tensor `name` exists with exactly `shape`.
  void require_shape(std::string_view name, std::span<const Index> shape) const {
    const SafeTensorInfo& t = info(name);
    if (!std::equal(t.shape.begin(), t.shape.end(), shape.begin(), shape.end()))
      throw Error(source_ + ": tensor '" + t.name + "' has shape " + detail::shape_text(t.shape) + ", expected " +
                  detail::shape_text(shape));
  }

  /// Copies tensor `name`, converted to S, into `out` (exactly numel values).
  template <class S>
  void read_into(std::string_view name, std::span<S> out) const {
    const SafeTensorInfo& t = info(name);
    if (static_cast<Index>(out.size()) != t.numel())
      throw Error(source_ + ": tensor '" + t.name + "' has " + std::to_string(t.numel()) + " elements, expected " +
                  std::to_string(out.size()));
    const unsigned char* p = bytes_.data() + data_start_ + t.begin;
    const auto n = out.size();
    const auto convert = [&](auto tag, auto&& fn) {
      using T = decltype(tag);
      for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<S>(fn(detail::load_le<T>(p + i * sizeof(T))));
    };
    const auto id = [](auto v) { return v; };
    const std::string& d = t.dtype;
    if (d == "F32") convert(float{}, id);
    else if (d == "F64") convert(double{}, id);
    else if (d == "F16") convert(std::uint16_t{}, detail::half_to_float);
    else if (d == "BF16") convert(std::uint16_t{}, detail::bfloat16_to_float);
    else if (d == "U8") convert(std::uint8_t{}, id);
    else if (d == "I8") convert(std::int8_t{}, id);
    else if (d == "BOOL") convert(std::uint8_t{}, [](std::uint8_t v) { return v != 0 ? 1 : 0; });
    else if (d == "U16") convert(std::uint16_t{}, id);
    else if (d == "I16") convert(std::int16_t{}, id);
    else if (d == "U32") convert(std::uint32_t{}, id);
    else if (d == "I32") convert(std::int32_t{}, id);
    else if (d == "U64") convert(std::uint64_t{}, id);
    else if (d == "I64") convert(std::int64_t{}, id);
    else
      throw Error(source_ + ": tensor '" + t.name + "' has dtype " + d +
                  ", which flowslam does not convert (export it as F32, F16 or BF16)");
  }

  /// Tensor `name` as a row-major Eigen tensor of rank R, converted to S; its shape must equal `shape`.
  template <class S, int R>
  [[nodiscard]] Eigen::Tensor<S, R, Eigen::RowMajor, Index> tensor(std::string_view name,
                                                                   const std::array<Index, R>& shape) const {
    require_shape(name, shape);
    Eigen::Tensor<S, R, Eigen::RowMajor, Index> out(shape);
    read_into<S>(name, std::span<S>(out.data(), static_cast<std::size_t>(out.size())));
    return out;
  }

  /// Tensor `name` as a row-major Eigen tensor of rank R with the file's shape (the rank must match).
  template <class S, int R>
  [[nodiscard]] Eigen::Tensor<S, R, Eigen::RowMajor, Index> tensor(std::string_view name) const {
    const SafeTensorInfo& t = info(name);
    if (static_cast<int>(t.shape.size()) != R)
      throw Error(source_ + ": tensor '" + t.name + "' has shape " + detail::shape_text(t.shape) + " (rank " +
                  std::to_string(t.shape.size()) + "), expected rank " + std::to_string(R));
    std::array<Index, R> shape{};
    std::copy(t.shape.begin(), t.shape.end(), shape.begin());
    return tensor<S, R>(name, shape);
  }

 private:
  SafeTensors() = default;

  [[nodiscard]] const SafeTensorInfo* find(std::string_view name) const noexcept {
    for (const auto& t : tensors_)
      if (t.name == name) return &t;
    return nullptr;
  }

  [[noreturn]] void fail(const std::string& what) const { throw Error(source_ + ": " + what); }

  void parse() {
    if (bytes_.size() < 8)
      fail("not a safetensors file: " + std::to_string(bytes_.size()) + " bytes, shorter than the 8-byte header length");
    const auto header_len = detail::load_le<std::uint64_t>(bytes_.data());
    if (header_len > kMaxHeaderBytes) fail("header length " + std::to_string(header_len) + " exceeds the 100 MB limit");
    if (header_len > bytes_.size() - 8)
      fail("header length " + std::to_string(header_len) + " runs past the end of the file (" +
           std::to_string(bytes_.size()) + " bytes): truncated file?");
    data_start_ = 8 + header_len;
    const std::uint64_t data_size = bytes_.size() - data_start_;
    const std::string_view text(reinterpret_cast<const char*>(bytes_.data() + 8), header_len);

    detail::JsonValue root;
    try {
      root = detail::JsonParser(text).parse_document();
    } catch (const detail::JsonError& e) {
      fail("the JSON header: " + e.message);
    }
    if (root.kind != detail::JsonValue::Kind::kObject) fail("the JSON header is not an object");

    for (const auto& [key, v] : root.object) {
      if (key == "__metadata__") {
        if (v.kind != detail::JsonValue::Kind::kObject) fail("__metadata__ is not an object");
        for (const auto& [mk, mv] : v.object) {
          if (mv.kind != detail::JsonValue::Kind::kString) fail("__metadata__ value '" + mk + "' is not a string");
          metadata_.emplace_back(mk, mv.string);
        }
        continue;
      }
      tensors_.push_back(parse_entry(key, v, data_size));
    }

    // The ranges must tile the data section: sorted by begin, each starts where the previous ended.
    std::vector<const SafeTensorInfo*> order;
    for (const auto& t : tensors_) order.push_back(&t);
    std::sort(order.begin(), order.end(), [](const auto* a, const auto* b) {
      return a->begin != b->begin ? a->begin < b->begin : a->end < b->end;
    });
    std::uint64_t expected = 0;
    const SafeTensorInfo* prev = nullptr;
    for (const SafeTensorInfo* t : order) {
      if (t->begin < expected)
        fail("tensor '" + t->name + "' (bytes " + std::to_string(t->begin) + "–" + std::to_string(t->end) +
             ") overlaps tensor '" + prev->name + "'");
      if (t->begin > expected)
        fail("tensor '" + t->name + "' starts at byte " + std::to_string(t->begin) + " of the data section but the " +
             (prev ? "previous tensor '" + prev->name + "' ends" : std::string("data section starts")) + " at byte " +
             std::to_string(expected) + " (a gap)");
      expected = t->end;
      prev = t;
    }
    if (expected != data_size)
      fail("the data section has " + std::to_string(data_size) + " bytes but the tensors" +
           (prev ? " end at byte " + std::to_string(expected) + " (after tensor '" + prev->name + "')"
                 : std::string(" are none")) +
           ": trailing bytes");
  }

  SafeTensorInfo parse_entry(const std::string& name, const detail::JsonValue& v, std::uint64_t data_size) const {
    using Kind = detail::JsonValue::Kind;
    const std::string where = "tensor '" + name + "': ";
    if (v.kind != Kind::kObject) fail(where + "header entry is not an object");
    SafeTensorInfo t;
    t.name = name;
    const auto* dtype = v.find("dtype");
    if (dtype == nullptr || dtype->kind != Kind::kString) fail(where + "missing or non-string \"dtype\"");
    t.dtype = dtype->string;
    const std::size_t elem = detail::safetensors_dtype_size(t.dtype);
    if (elem == 0) fail(where + "unknown dtype \"" + t.dtype + "\"");

    const auto* shape = v.find("shape");
    if (shape == nullptr || shape->kind != Kind::kArray) fail(where + "missing or non-array \"shape\"");
    std::uint64_t numel = 1;
    for (const auto& d : shape->array) {
      if (d.kind != Kind::kNumber || !d.is_integer || d.integer < 0)
        fail(where + "\"shape\" must hold non-negative integers");
      if (d.integer > 0 && numel > std::numeric_limits<std::uint64_t>::max() / static_cast<std::uint64_t>(d.integer))
        fail(where + "\"shape\" overflows");
      numel *= static_cast<std::uint64_t>(d.integer);
      t.shape.push_back(static_cast<Index>(d.integer));
    }

    const auto* off = v.find("data_offsets");
    if (off == nullptr || off->kind != Kind::kArray || off->array.size() != 2)
      fail(where + "missing \"data_offsets\" or not a pair [begin, end]");
    for (const auto& o : off->array)
      if (o.kind != Kind::kNumber || !o.is_integer || o.integer < 0)
        fail(where + "\"data_offsets\" must be non-negative integers");
    t.begin = static_cast<std::uint64_t>(off->array[0].integer);
    t.end = static_cast<std::uint64_t>(off->array[1].integer);
    if (t.end < t.begin) fail(where + "data_offsets end < begin");
    if (numel > std::numeric_limits<std::uint64_t>::max() / elem) fail(where + "\"shape\" overflows");
    if (t.end - t.begin != numel * elem)
      fail(where + "shape " + detail::shape_text(t.shape) + " of " + t.dtype + " needs " +
           std::to_string(numel * elem) + " bytes but data_offsets [" + std::to_string(t.begin) + ", " +
           std::to_string(t.end) + "] span " + std::to_string(t.end - t.begin));
    if (t.end > data_size)
      fail(where + "data_offsets [" + std::to_string(t.begin) + ", " + std::to_string(t.end) +
           "] run past the end of the data section (" + std::to_string(data_size) + " bytes): truncated file?");
    return t;
  }

  std::string source_;
  std::vector<unsigned char> bytes_;
  std::uint64_t data_start_ = 0;
  std::vector<SafeTensorInfo> tensors_;
  std::vector<std::pair<std::string, std::string>> metadata_;
};

/// Builds a safetensors file (F32 tensors, or raw bytes of any dtype) in the order added.
class SafeTensorsWriter {
 public:
  /// Adds an F32 tensor of `shape` with row-major `values` (converted from S).
  template <class S>
  void add(std::string name, std::vector<Index> shape, std::span<const S> values) {
    Index n = 1;
    for (const Index d : shape) n *= d;
    if (n != static_cast<Index>(values.size()))
      throw Error("SafeTensorsWriter: tensor '" + name + "' has " + std::to_string(values.size()) +
                  " values for shape " + detail::shape_text(shape));
    std::vector<unsigned char> raw(values.size() * 4);
    for (std::size_t i = 0; i < values.size(); ++i) detail::store_le<float>(raw.data() + 4 * i, static_cast<float>(values[i]));
    add_raw(std::move(name), "F32", std::move(shape), std::move(raw));
  }
  /// Adds a row-major Eigen tensor as F32.
  template <class S, int R>
  void add(std::string name, const Eigen::Tensor<S, R, Eigen::RowMajor, Index>& t) {
    std::vector<Index> shape(t.dimensions().begin(), t.dimensions().end());
    add<S>(std::move(name), std::move(shape), std::span<const S>(t.data(), static_cast<std::size_t>(t.size())));
  }
  /// Adds already-encoded little-endian bytes with the given dtype name (no checks: `load` validates).
  void add_raw(std::string name, std::string dtype, std::vector<Index> shape, std::vector<unsigned char> bytes) {
    entries_.push_back({std::move(name), std::move(dtype), std::move(shape), std::move(bytes)});
  }
  void set_metadata(std::string key, std::string value) { metadata_.emplace_back(std::move(key), std::move(value)); }

  /// The encoded file: header length, JSON padded with spaces to a multiple of 8, data.
  [[nodiscard]] std::vector<unsigned char> bytes() const {
    std::string json = "{";
    bool first = true;
    if (!metadata_.empty()) {
      json += "\"__metadata__\":{";
      for (std::size_t i = 0; i < metadata_.size(); ++i) {
        if (i) json += ',';
        detail::json_escape_to(json, metadata_[i].first);
        json += ':';
        detail::json_escape_to(json, metadata_[i].second);
      }
      json += '}';
      first = false;
    }
    std::uint64_t offset = 0;
    for (const auto& e : entries_) {
      if (!first) json += ',';
      first = false;
      detail::json_escape_to(json, e.name);
      json += ":{\"dtype\":";
      detail::json_escape_to(json, e.dtype);
      json += ",\"shape\":" + detail::shape_text(e.shape) + ",\"data_offsets\":[" + std::to_string(offset) + "," +
              std::to_string(offset + e.bytes.size()) + "]}";
      offset += e.bytes.size();
    }
    json += '}';
    while (json.size() % 8 != 0) json += ' ';
    std::vector<unsigned char> out(8 + json.size());
    detail::store_le<std::uint64_t>(out.data(), json.size());
    std::memcpy(out.data() + 8, json.data(), json.size());
    for (const auto& e : entries_) out.insert(out.end(), e.bytes.begin(), e.bytes.end());
    return out;
  }

  void write(const std::filesystem::path& path) const {
    const auto b = bytes();
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out || !out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size())))
      throw Error(path.string() + ": cannot write safetensors file");
  }

 private:
  struct Entry {
    std::string name;
    std::string dtype;
    std::vector<Index> shape;
    std::vector<unsigned char> bytes;
  };
  std::vector<Entry> entries_;
  std::vector<std::pair<std::string, std::string>> metadata_;
};

FLOWSLAM_END_NAMESPACE

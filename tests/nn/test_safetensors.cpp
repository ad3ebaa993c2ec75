// SPDX-License-Identifier: BSD-3-Clause
// nn/ safetensors reader: round trip, dtype conversion, and one clear error per kind of bad file.
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "flowslam/nn/safetensors.hpp"
#include "reference.hpp"

using namespace flowslam;
using namespace flowslam::nn_test;

namespace {

using Bytes = std::vector<unsigned char>;

/// header length (LE u64) + JSON + data; `declared_len` overrides the length field.
Bytes make_file(const std::string& json, const Bytes& data, std::int64_t declared_len = -1) {
  Bytes b(8 + json.size() + data.size());
  const std::uint64_t n = declared_len >= 0 ? static_cast<std::uint64_t>(declared_len) : json.size();
  for (int i = 0; i < 8; ++i) b[static_cast<std::size_t>(i)] = static_cast<unsigned char>((n >> (8 * i)) & 0xFF);
  std::copy(json.begin(), json.end(), b.begin() + 8);
  std::copy(data.begin(), data.end(), b.begin() + 8 + static_cast<std::ptrdiff_t>(json.size()));
  return b;
}

Bytes f32_bytes(std::initializer_list<float> v) {
  Bytes b(v.size() * 4);
  std::size_t i = 0;
  for (const float f : v) std::memcpy(b.data() + 4 * i++, &f, 4);
  return b;
}

void write_bytes(const std::filesystem::path& p, const Bytes& b) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

/// Writes `bytes` to DIR/NAME and returns the error message `load` throws (empty if none).
std::string load_error(const std::filesystem::path& dir, const std::string& name, const Bytes& bytes) {
  write_bytes(dir / name, bytes);
  try {
    (void)SafeTensors::load(dir / name);
  } catch (const Error& e) {
    return e.what();
  }
  return {};
}

const std::string kTwo =
    R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"F32","shape":[1,1],"data_offsets":[8,12]}})";

}  // namespace

TEST_CASE("safetensors: writer and reader round-trip names, shapes, values and metadata", "[nn][safetensors]") {
  Tensor3<float> t(2, 3, 4);
  for (Index i = 0; i < t.size(); ++i) t.data()[i] = 0.25f * static_cast<float>(i) - 1.0f;
  Tensor1<double> v(3);
  v.setValues({1.5, -2.0, 1e-3});
  SafeTensorsWriter w;
  w.add("z.last", t);  // header order is kept, whatever the names
  w.add("a.first", v);
  w.set_metadata("note", "quote \" backslash \\ tab \t unicode é");
  const auto dir = temp_dir("roundtrip");
  w.write(dir / "rt.safetensors");
  const SafeTensors st = SafeTensors::load(dir / "rt.safetensors");
  CHECK(st.size() == 2);
  CHECK(st.names() == std::vector<std::string>{"z.last", "a.first"});
  CHECK(st.info("z.last").dtype == "F32");
  CHECK(st.info("z.last").shape == std::vector<Index>{2, 3, 4});
  REQUIRE(st.metadata().size() == 1);
  CHECK(st.metadata()[0].second == "quote \" backslash \\ tab \t unicode é");
  const auto back = st.tensor<float, 3>("z.last");
  for (Index i = 0; i < t.size(); ++i) CHECK(back.data()[i] == t.data()[i]);
  const auto vd = st.tensor<double, 1>("a.first", {3});
  CHECK(vd(0) == 1.5);
  CHECK(vd(1) == -2.0);
  CHECK(vd(2) == static_cast<double>(1e-3f));  // stored as F32
  // The file on disk is 8-byte aligned JSON padded with spaces.
  CHECK((std::filesystem::file_size(dir / "rt.safetensors") - 8 - 4 * (24 + 3)) % 8 == 0);
  std::filesystem::remove_all(dir);
}

TEST_CASE("safetensors: F16, BF16, F64 and integer dtypes are converted exactly", "[nn][safetensors]") {
  SafeTensorsWriter w;
  // IEEE half: 1, −2, 65504 (max), 2^−24 (smallest subnormal), 0.333 (≈ 0x3555), −0, +inf
  const std::vector<std::uint16_t> halves{0x3C00, 0xC000, 0x7BFF, 0x0001, 0x3555, 0x8000, 0x7C00};
  Bytes hb;
  for (const auto h : halves) {
    hb.push_back(static_cast<unsigned char>(h & 0xFF));
    hb.push_back(static_cast<unsigned char>(h >> 8));
  }
  w.add_raw("half", "F16", {7}, hb);
  w.add_raw("bf16", "BF16", {2}, Bytes{0x80, 0x3F, 0x49, 0x40});  // 1.0, 3.140625
  double d = -0.1;
  Bytes db(8);
  std::memcpy(db.data(), &d, 8);
  w.add_raw("f64", "F64", {1}, db);
  w.add_raw("u8", "U8", {3}, Bytes{0, 128, 255});
  w.add_raw("i32", "I32", {1}, Bytes{0xFE, 0xFF, 0xFF, 0xFF});  // −2
  w.add_raw("f8", "F8_E4M3", {1}, Bytes{0x38});
  const SafeTensors st = SafeTensors::from_bytes(w.bytes(), "dtypes.safetensors");
  const auto h = st.tensor<float, 1>("half");
  CHECK(h(0) == 1.0f);
  CHECK(h(1) == -2.0f);
  CHECK(h(2) == 65504.0f);
  CHECK(h(3) == std::ldexp(1.0f, -24));
  CHECK(h(4) == 0.333251953125f);
  CHECK(std::signbit(h(5)));
  CHECK(std::isinf(h(6)));
  const auto b = st.tensor<float, 1>("bf16");
  CHECK(b(0) == 1.0f);
  CHECK(b(1) == 3.140625f);
  CHECK(st.tensor<double, 1>("f64")(0) == -0.1);
  const auto u = st.tensor<float, 1>("u8");
  CHECK(u(1) == 128.0f);
  CHECK(u(2) == 255.0f);
  CHECK(st.tensor<float, 1>("i32")(0) == -2.0f);
  CHECK_THROWS_WITH((st.tensor<float, 1>("f8")), Catch::Contains("dtypes.safetensors") && Catch::Contains("'f8'") &&
                                                   Catch::Contains("F8_E4M3"));
}

TEST_CASE("safetensors: every malformed file is an error naming the file and the tensor", "[nn][safetensors]") {
  const auto dir = temp_dir("bad");
  const Bytes data12 = f32_bytes({1, 2, 3});
  REQUIRE(load_error(dir, "good.safetensors", make_file(kTwo, data12)).empty());

  struct Bad {
    const char* file;
    Bytes bytes;
    std::vector<std::string> expect;
  };
  const std::vector<Bad> cases = {
      {"short.st", Bytes{1, 2, 3}, {"shorter than the 8-byte header length"}},
      {"hdr_past_end.st", make_file(kTwo, data12, static_cast<std::int64_t>(kTwo.size() + 13)),
       {"runs past the end of the file", "truncated"}},
      {"hdr_huge.st", make_file(kTwo, data12, std::int64_t{1} << 40), {"exceeds the 100 MB limit"}},
      {"bad_json.st", make_file(R"({"a":{"dtype":"F32",)", data12), {"JSON header", "byte"}},
      {"trailing_json.st", make_file(kTwo + "x", data12), {"trailing characters"}},
      {"not_object.st", make_file("[1,2]", {}), {"not an object"}},
      {"dup_key.st",
       make_file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},"a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
                 f32_bytes({1, 2})),
       {"duplicate key \"a\""}},
      {"no_dtype.st", make_file(R"({"w":{"shape":[1],"data_offsets":[0,4]}})", f32_bytes({1})), {"'w'", "\"dtype\""}},
      {"bad_dtype.st", make_file(R"({"w":{"dtype":"F31","shape":[1],"data_offsets":[0,4]}})", f32_bytes({1})),
       {"'w'", "unknown dtype \"F31\""}},
      {"neg_shape.st", make_file(R"({"w":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", f32_bytes({1})),
       {"'w'", "non-negative integers"}},
      {"float_shape.st", make_file(R"({"w":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", f32_bytes({1})),
       {"'w'", "non-negative integers"}},
      {"no_offsets.st", make_file(R"({"w":{"dtype":"F32","shape":[1]}})", f32_bytes({1})), {"'w'", "data_offsets"}},
      {"size_mismatch.st", make_file(R"({"w":{"dtype":"F32","shape":[2,2],"data_offsets":[0,12]}})", data12),
       {"'w'", "[2, 2] of F32 needs 16 bytes", "span 12"}},
      {"truncated.st", make_file(kTwo, f32_bytes({1, 2})), {"'b'", "run past the end of the data section", "truncated"}},
      {"overlap.st",
       make_file(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
                 f32_bytes({1, 2})),
       {"'b'", "overlaps tensor 'a'"}},
      {"gap.st",
       make_file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},"b":{"dtype":"F32","shape":[1],"data_offsets":[8,12]}})",
                 data12),
       {"'b'", "a gap"}},
      {"trailing.st", make_file(kTwo, f32_bytes({1, 2, 3, 4})), {"trailing bytes", "'b'"}},
      {"meta.st", make_file(R"({"__metadata__":{"k":1}})", {}), {"__metadata__ value 'k' is not a string"}},
  };
  for (const Bad& c : cases) {
    INFO(c.file);
    const std::string msg = load_error(dir, c.file, c.bytes);
    REQUIRE_FALSE(msg.empty());
    CHECK_THAT(msg, Catch::StartsWith((dir / c.file).string() + ": "));
    for (const auto& e : c.expect) CHECK_THAT(msg, Catch::Contains(e));
  }

  // Lookups on a valid file: a missing tensor, a wrong shape, a wrong rank, a wrong element count.
  write_bytes(dir / "good.safetensors", make_file(kTwo, data12));
  const SafeTensors st = SafeTensors::load(dir / "good.safetensors");
  const std::string path = (dir / "good.safetensors").string();
  CHECK_THROWS_WITH((st.tensor<float, 1>("c")), Catch::StartsWith(path) && Catch::Contains("no tensor 'c'"));
  CHECK_THROWS_WITH((st.tensor<float, 1>("a", {3})),
                    Catch::StartsWith(path) && Catch::Contains("'a' has shape [2], expected [3]"));
  CHECK_THROWS_WITH((st.tensor<float, 2>("a")), Catch::Contains("'a'") && Catch::Contains("expected rank 2"));
  std::vector<float> three(3);
  CHECK_THROWS_WITH(st.read_into<float>("b", three), Catch::Contains("'b' has 1 elements, expected 3"));
  CHECK(st.tensor<float, 2>("b", {1, 1})(0, 0) == 3.0f);
  CHECK_THROWS_WITH(SafeTensors::load(dir / "absent.safetensors"), Catch::Contains("absent.safetensors: cannot open"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("safetensors: JSON escapes in names and an empty file section are accepted", "[nn][safetensors]") {
  const SafeTensors st = SafeTensors::from_bytes(
      make_file(R"({"__metadata__":{"s":"caf\u00e9 \ud83d\ude00"}, "w\/\"q\"":{"dtype":"F32","shape":[0],"data_offsets":[0,0]}})",
                {}),
      "esc.safetensors");
  CHECK(st.contains("w/\"q\""));
  CHECK(st.info("w/\"q\"").numel() == 0);
  CHECK(st.metadata()[0].second == "café \xF0\x9F\x98\x80");
}

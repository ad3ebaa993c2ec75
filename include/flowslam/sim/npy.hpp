// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: minimal NumPy .npy (format 1.0) writer and reader for float32 / uint8 arrays.
#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// Writes raw C-order data of NumPy dtype `descr` ('<f4', '|u1') and any `shape` as a .npy file (NumPy
/// NEP 1: magic, version 1.0, little-endian uint16 header length, ASCII dict padded with spaces to a
/// multiple of 64 bytes and ended by '\n'). This machine is little-endian, so data is written as is.
inline void write_npy_raw(const std::filesystem::path& path, const std::string& descr, const std::vector<std::size_t>& shape,
                          const void* data, std::size_t bytes) {
  std::string dims;
  // NumPy's repr: "(480, 640)", "(480, 640, 2)", a 1-tuple as "(5,)".
  for (std::size_t i = 0; i < shape.size(); ++i) dims += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) dims += ",";
  std::string dict = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  const std::size_t preamble = 10;
  const std::size_t total = preamble + dict.size() + 1;
  const std::size_t padded = (total + 63) / 64 * 64;
  dict.append(padded - total, ' ');
  dict.push_back('\n');
  const auto hlen = static_cast<std::uint16_t>(dict.size());
  std::ofstream f(path, std::ios::binary);
  if (!f) throw Error("write_npy: cannot open " + path.string() + " for writing");
  const char magic[8] = {'\x93', 'N', 'U', 'M', 'P', 'Y', 1, 0};
  f.write(magic, 8);
  const char len[2] = {static_cast<char>(hlen & 0xFF), static_cast<char>(hlen >> 8)};
  f.write(len, 2);
  f.write(dict.data(), static_cast<std::streamsize>(dict.size()));
  f.write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
  if (!f) throw Error("write_npy: write failed for " + path.string());
}

/// Writes a continuous cv::Mat (CV_32F with 1 or 2 channels, or CV_8U with 1 channel) as a C-order
/// .npy file of shape (rows, cols) or (rows, cols, channels). Format: NumPy NEP 1 (magic, version 1.0,
/// little-endian uint16 header length, ASCII dict padded with spaces to a multiple of 64 bytes, '\n').
/// This machine is little-endian, so the raw buffer is written as is.
inline void write_npy(const std::filesystem::path& path, const cv::Mat& m) {
  const int depth = m.depth();
  const int ch = m.channels();
  if (!((depth == CV_32F && (ch == 1 || ch == 2)) || (depth == CV_8U && ch == 1)))
    throw Error("write_npy: " + path.string() + ": only CV_32F (1/2 channels) and CV_8U supported");
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  std::vector<std::size_t> shape = {static_cast<std::size_t>(c.rows), static_cast<std::size_t>(c.cols)};
  if (ch > 1) shape.push_back(static_cast<std::size_t>(ch));
  write_npy_raw(path, depth == CV_32F ? "<f4" : "|u1", shape, c.data, c.total() * c.elemSize());
}

/// Reads a .npy written by write_npy (or NumPy) holding '<f4' or '|u1' data in C order, 2 or 3 dims.
[[nodiscard]] inline cv::Mat read_npy(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("read_npy: cannot open " + path.string());
  char pre[10];
  f.read(pre, 10);
  if (!f || std::memcmp(pre, "\x93NUMPY", 6) != 0 || pre[6] != 1)
    throw Error("read_npy: " + path.string() + ": not a version-1 .npy file");
  const std::size_t hlen = static_cast<unsigned char>(pre[8]) | (static_cast<unsigned char>(pre[9]) << 8);
  std::string dict(hlen, '\0');
  f.read(dict.data(), static_cast<std::streamsize>(hlen));
  if (!f) throw Error("read_npy: " + path.string() + ": truncated header");
  int depth = -1;
  if (dict.find("'<f4'") != std::string::npos) depth = CV_32F;
  if (dict.find("'|u1'") != std::string::npos || dict.find("'u1'") != std::string::npos) depth = CV_8U;
  if (depth < 0) throw Error("read_npy: " + path.string() + ": unsupported dtype in " + dict);
  if (dict.find("'fortran_order': False") == std::string::npos)
    throw Error("read_npy: " + path.string() + ": Fortran order unsupported");
  const auto lp = dict.find('(', dict.find("'shape'"));
  const auto rp = dict.find(')', lp);
  std::vector<int> shape;
  std::string inner = dict.substr(lp + 1, rp - lp - 1);
  std::size_t pos = 0;
  while (pos < inner.size()) {
    const auto comma = inner.find(',', pos);
    const std::string tok = inner.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    if (tok.find_first_of("0123456789") != std::string::npos) shape.push_back(std::stoi(tok));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  if (shape.size() < 2 || shape.size() > 3) throw Error("read_npy: " + path.string() + ": need 2 or 3 dims");
  const int ch = shape.size() == 3 ? shape[2] : 1;
  cv::Mat m(shape[0], shape[1], CV_MAKETYPE(depth, ch));
  f.read(reinterpret_cast<char*>(m.data), static_cast<std::streamsize>(m.total() * m.elemSize()));
  if (!f) throw Error("read_npy: " + path.string() + ": truncated data");
  return m;
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io: ORB-SLAM3 settings YAML (the old `Camera.fx` format and `File.version: "1.0"`), read and write.
#pragma once

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/io/detail/parse.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// ORB-SLAM3's default frame rate when a settings file gives none (System/Settings.cc reads `Camera.fps`;
/// the example files use 20–30). TartanAir readers pass kTartanAirFps instead.
inline constexpr double kDefaultFps = 30.0;

/// Intrinsic calibration of one monocular camera, as plain data (the camera model classes live in
/// geometry/camera/ and are built from this).
struct CameraCalibration {
  /// Projection + distortion model: ORB-SLAM3's `Camera.type` "PinHole" (radial-tangential, OpenCV order)
  /// or "KannalaBrandt8" (equidistant fisheye, Kannala & Brandt 2006).
  enum class Model { pinhole_radtan, kannala_brandt };

  Model model = Model::pinhole_radtan;
  int width = 0;   ///< image width in pixels (`Camera.width`); 0 = not given (dataset readers fill it in)
  int height = 0;  ///< image height in pixels (`Camera.height`); 0 = not given
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  /// pinhole_radtan: empty (no distortion), {k1, k2, p1, p2} or {k1, k2, p1, p2, k3} (OpenCV's order);
  /// kannala_brandt: {k1, k2, k3, k4}.
  std::vector<double> distortion;
  std::optional<int> new_width;   ///< `Camera.newWidth`: ORB-SLAM3 resizes images to this before tracking
  std::optional<int> new_height;  ///< `Camera.newHeight`
  double fps = kDefaultFps;       ///< `Camera.fps`
  /// `Camera.RGB`: ORB-SLAM3's colour-order flag. 1 → a colour image is turned grey with cv::COLOR_RGB2GRAY,
  /// 0 → cv::COLOR_BGR2GRAY, applied to the buffer cv::imread returns (which is BGR): this reproduces
  /// ORB-SLAM3's Tracking::GrabImageMonocular exactly, including its swapped weights when the flag is 1.
  bool rgb = true;

  friend bool operator==(const CameraCalibration&, const CameraCalibration&) = default;
};

/// `ORBextractor.*`; defaults are ORB-SLAM3's example settings (1000 features, 1.2, 8 levels, FAST 20/7).
struct OrbExtractorSettings {
  int n_features = 1000;      ///< `ORBextractor.nFeatures`
  double scale_factor = 1.2;  ///< `ORBextractor.scaleFactor` (> 1)
  int n_levels = 8;           ///< `ORBextractor.nLevels`
  int ini_th_fast = 20;       ///< `ORBextractor.iniThFAST`
  int min_th_fast = 7;        ///< `ORBextractor.minThFAST` (≤ iniThFAST)

  friend bool operator==(const OrbExtractorSettings&, const OrbExtractorSettings&) = default;
};

/// Everything flowslam takes from an ORB-SLAM3 settings file.
struct Settings {
  CameraCalibration camera;
  OrbExtractorSettings orb;
  /// Camera-to-body (IMU) transform: ORB-SLAM3's `Tbc` (old format) or `IMU.T_b_c1` (1.0), 4×4 opencv-matrix.
  /// Used by the UZH-FPV reader to turn IMU ground truth into camera poses.
  std::optional<SE3d> T_body_cam;
  /// Keys that were accepted but not used, one human-readable line each (never an error).
  std::vector<std::string> warnings;
  /// The file read (empty for built-in defaults).
  std::filesystem::path source;
};

namespace detail {

inline std::string yaml_type_name(const cv::FileNode& n) {
  if (n.isInt()) return "an integer";
  if (n.isReal()) return "a real number";
  if (n.isString()) return "a string ('" + n.string() + "')";
  if (n.isMap()) return "a map";
  if (n.isSeq()) return "a sequence";
  return "nothing";
}

/// One top-level `key: value` line of a YAML file as written (for line numbers and range checks that
/// cv::FileStorage cannot give: it wraps integers beyond 32 bits silently).
struct YamlRawEntry {
  long line = 0;
  std::string value;  ///< the value text, trimmed, without a trailing comment
};

/// The top-level `key: value` lines of `text` (keys starting at column 0).
inline std::vector<std::pair<std::string, YamlRawEntry>> scan_top_level_keys(const std::string& text) {
  std::vector<std::pair<std::string, YamlRawEntry>> out;
  std::istringstream in(text);
  std::string raw;
  long number = 0;
  while (std::getline(in, raw)) {
    ++number;
    if (raw.empty() || raw[0] == ' ' || raw[0] == '\t' || raw[0] == '#' || raw[0] == '%' || raw[0] == '-') continue;
    const auto colon = raw.find(':');
    if (colon == std::string::npos) continue;
    std::string value = raw.substr(colon + 1);
    // A comment starts at " #" outside quotes; the numeric values checked against this never contain quotes.
    if (const auto hash = value.find(" #"); hash != std::string::npos && value.find('"') == std::string::npos) {
      value.resize(hash);
    }
    const auto trimmed = [](std::string_view v) {
      const auto b = v.find_first_not_of(" \t\r");
      if (b == std::string_view::npos) return std::string();
      const auto e = v.find_last_not_of(" \t\r");
      return std::string(v.substr(b, e - b + 1));
    };
    out.emplace_back(trimmed(raw.substr(0, colon)), YamlRawEntry{number, trimmed(value)});
  }
  return out;
}

/// Typed, validating access to the top-level keys of one OpenCV-YAML file; remembers which keys were used.
///
/// The file is read with cv::FileStorage (as ORB-SLAM3 reads it); OpenCV's exceptions become flowslam::Error. A
/// file that lacks the `%YAML` directive (e.g. EuRoC's sensor.yaml) is read with "%YAML:1.0\n" put in front,
/// which cv::FileStorage requires (OpenCV's own parse-error line numbers then count that line too). A key given
/// twice at the top level is an error (cv::FileStorage would keep both and answer with the first).
class YamlKeys {
 public:
  explicit YamlKeys(std::filesystem::path path) : path_(std::move(path)) {
    std::ifstream in(path_, std::ios::binary);
    if (!in) throw Error("cannot open settings file '" + path_.string() + "'");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (text.find_first_not_of(" \t\r\n") == std::string::npos) {
      throw Error("settings file '" + path_.string() + "' is empty");
    }
    for (auto& [key, entry] : scan_top_level_keys(text)) raw_.emplace(key, std::move(entry));
    if (text.rfind("%YAML", 0) != 0) text = "%YAML:1.0\n" + text;
    try {
      fs_.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    } catch (const cv::Exception& e) {
      throw Error("settings file '" + path_.string() + "' is not valid YAML: " + e.err);
    }
    if (!fs_.isOpened() || !fs_.root().isMap()) {
      throw Error("settings file '" + path_.string() + "' is not a YAML map of keys");
    }
    std::set<std::string> seen;
    const cv::FileNode root = fs_.root();
    for (auto it = root.begin(); it != root.end(); ++it) {
      const std::string name = (*it).name();
      if (!seen.insert(name).second) fail(name, "given more than once");
    }
  }

  [[nodiscard]] bool has(const std::string& key) const { return !fs_[key].empty() && !fs_[key].isNone(); }

  [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }

  [[noreturn]] void fail(const std::string& key, const std::string& message) const {
    const auto it = raw_.find(key);
    const std::string where = it != raw_.end() ? ", line " + std::to_string(it->second.line) : std::string();
    throw Error("settings file '" + path_.string() + "'" + where + ": key '" + key + "': " + message);
  }

  /// A required number (YAML int or real), finite, optionally > 0.
  double number(const std::string& key, bool positive = false, const std::string& hint = "") {
    if (!has(key)) fail(key, "missing (required)" + hint);
    return *opt_number(key, positive);
  }

  std::optional<double> opt_number(const std::string& key, bool positive = false) {
    if (!has(key)) return std::nullopt;
    used_.insert(key);
    const cv::FileNode n = fs_[key];
    if (!n.isInt() && !n.isReal()) fail(key, "expected a number, found " + yaml_type_name(n));
    const double v = n.isInt() ? static_cast<double>(static_cast<int>(n)) : n.real();
    if (!std::isfinite(v)) fail(key, "expected a finite number");
    if (n.isInt()) {  // cv::FileStorage keeps 32 bits: make sure the text said the same number.
      if (const auto it = raw_.find(key); it != raw_.end()) {
        if (const auto exact = parse_int64(it->second.value); exact && static_cast<double>(*exact) != v) {
          fail(key, "integer " + it->second.value + " out of range");
        }
      }
    }
    if (positive && !(v > 0.0)) fail(key, "expected a number > 0, found " + format(v));
    return v;
  }

  /// A required or optional YAML integer within [lo, hi].
  int integer(const std::string& key, int lo, int hi) {
    if (!has(key)) fail(key, "missing (required)");
    return *opt_integer(key, lo, hi);
  }

  std::optional<int> opt_integer(const std::string& key, int lo, int hi) {
    if (!has(key)) return std::nullopt;
    used_.insert(key);
    const cv::FileNode n = fs_[key];
    if (!n.isInt()) fail(key, "expected an integer, found " + yaml_type_name(n));
    const int v = static_cast<int>(n);
    // cv::FileStorage keeps 32 bits: make sure the text said the same number.
    if (const auto it = raw_.find(key); it != raw_.end()) {
      if (const auto exact = parse_int64(it->second.value); exact && *exact != v) {
        fail(key, "integer " + it->second.value + " out of range");
      }
    }
    if (v < lo || v > hi) {
      fail(key, "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], found " +
                    std::to_string(v));
    }
    return v;
  }

  std::optional<std::string> opt_string(const std::string& key) {
    if (!has(key)) return std::nullopt;
    used_.insert(key);
    const cv::FileNode n = fs_[key];
    if (!n.isString()) fail(key, "expected a string, found " + yaml_type_name(n));
    return n.string();
  }

  /// An optional 4×4 rigid transform given as an `!!opencv-matrix` (or a map with rows/cols/data, as in
  /// EuRoC's sensor.yaml). The rotation block must be orthonormal to 1e-3 (then it is re-orthonormalised,
  /// since files keep 6–9 digits) and the last row must be 0 0 0 1.
  std::optional<SE3d> opt_rigid_transform(const std::string& key) {
    if (!has(key)) return std::nullopt;
    used_.insert(key);
    const cv::FileNode n = fs_[key];
    if (!n.isMap()) fail(key, "expected a 4x4 matrix, found " + yaml_type_name(n));
    std::vector<double> data;
    try {
      if (!n["dt"].empty()) {  // !!opencv-matrix
        cv::Mat m;
        n >> m;
        if (m.rows != 4 || m.cols != 4 || m.channels() != 1) fail(key, "expected a 4x4 matrix");
        m.convertTo(m, CV_64F);
        data.assign(m.begin<double>(), m.end<double>());
      } else {
        const cv::FileNode d = n["data"];
        if (!d.isSeq()) fail(key, "expected a 4x4 matrix with a 'data' sequence");
        for (const auto& e : d) {
          if (!e.isInt() && !e.isReal()) fail(key, "matrix entry is " + yaml_type_name(e) + ", not a number");
          data.push_back(e.isInt() ? static_cast<double>(static_cast<int>(e)) : e.real());
        }
        const cv::FileNode r = n["rows"];
        const cv::FileNode c = n["cols"];
        if ((!r.empty() && (!r.isInt() || static_cast<int>(r) != 4)) ||
            (!c.empty() && (!c.isInt() || static_cast<int>(c) != 4))) {
          fail(key, "expected rows: 4 and cols: 4");
        }
      }
    } catch (const cv::Exception& e) {
      fail(key, "cannot read the matrix: " + e.err);
    }
    if (data.size() != 16) fail(key, "expected 16 matrix entries, found " + std::to_string(data.size()));
    Mat4d T;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        const double v = data[static_cast<std::size_t>(4 * r + c)];
        if (!std::isfinite(v)) fail(key, "matrix entries must be finite");
        T(r, c) = v;
      }
    }
    if ((T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
      fail(key, "the last row of a rigid transform must be 0 0 0 1");
    }
    const Mat3d R = T.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Mat3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0.0) {
      fail(key, "the rotation block is not a rotation (orthonormal to 1e-3, det +1)");
    }
    // Nearest rotation through the quaternion (Eigen's robust matrix → quaternion conversion).
    const Eigen::Quaterniond q = Eigen::Quaterniond(R).normalized();
    return SE3d(q, Vec3d(T.topRightCorner<3, 1>()));
  }

  /// A required sequence of numbers with `count` entries (0 = any).
  std::vector<double> number_seq(const std::string& key, std::size_t count) {
    if (!has(key)) fail(key, "missing (required)");
    used_.insert(key);
    const cv::FileNode n = fs_[key];
    if (!n.isSeq()) fail(key, "expected a sequence of numbers, found " + yaml_type_name(n));
    std::vector<double> out;
    for (const auto& e : n) {
      if (!e.isInt() && !e.isReal()) fail(key, "entry is " + yaml_type_name(e) + ", not a number");
      const double v = e.isInt() ? static_cast<double>(static_cast<int>(e)) : e.real();
      if (!std::isfinite(v)) fail(key, "entries must be finite");
      out.push_back(v);
    }
    if (count != 0 && out.size() != count) {
      fail(key, "expected " + std::to_string(count) + " numbers, found " + std::to_string(out.size()));
    }
    return out;
  }

  void mark_used(const std::string& key) { used_.insert(key); }

  /// Top-level keys never asked for.
  [[nodiscard]] std::vector<std::string> unused_keys() const {
    std::vector<std::string> out;
    const cv::FileNode root = fs_.root();
    for (auto it = root.begin(); it != root.end(); ++it) {
      const std::string name = (*it).name();
      if (!used_.count(name)) out.push_back(name);
    }
    return out;
  }

  static std::string format(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
  }

 private:
  std::filesystem::path path_;
  cv::FileStorage fs_;
  std::map<std::string, YamlRawEntry> raw_;
  std::set<std::string> used_;
};

/// True for ORB-SLAM3 keys that a monocular flowslam run reads nowhere (viewer, IMU, stereo, RGB-D, atlas).
inline bool is_known_unused_orbslam3_key(std::string_view key) {
  constexpr std::string_view kPrefixes[] = {"Viewer.", "IMU.", "Stereo.", "Camera2.", "System.", "RGBD.",
                                            "LoopClosing."};
  constexpr std::string_view kKeys[] = {"Tlr", "ThDepth", "DepthMapFactor", "Camera.bf"};
  for (const auto p : kPrefixes) {
    if (key.substr(0, p.size()) == p) return true;
  }
  return std::find(std::begin(kKeys), std::end(kKeys), key) != std::end(kKeys);
}

/// Shortest text that reads back as exactly `v` (std::to_chars), with a '.' so YAML sees a real number.
inline std::string format_yaml_real(double v) {
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), v);
  FLOWSLAM_ASSERT(ec == std::errc(), "to_chars(double) cannot fail with 64 characters");
  std::string s(buf, ptr);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

}  // namespace detail

/// Reads an ORB-SLAM3 settings file (old format, or `File.version: "1.0"`).
///
/// Required: fx fy cx cy (`Camera.*` old, `Camera1.*` 1.0). `Camera.width`/`Camera.height` go together and
/// are 0 when absent (ORB-SLAM2-era files lack them; the dataset readers take them from the first image). Distortion:
/// PinHole takes none, or k1 k2 p1 p2 [k3] (k1 present ⇒ k2 p1 p2 required); KannalaBrandt8 takes k1..k4.
/// Optional with ORB-SLAM3's defaults: `Camera.type` ("PinHole"), `Camera.fps` (`default_fps`),
/// `Camera.RGB` (1), `Camera.newWidth/newHeight` (both or neither), `ORBextractor.*`, `Tbc`/`IMU.T_b_c1`.
/// A known key with a wrong type or out-of-range value, or a missing required key, is a flowslam::Error
/// naming the file and the key; unknown keys (and ORB-SLAM3 keys flowslam does not use) land in `warnings`.
[[nodiscard]] inline Settings read_settings(const std::filesystem::path& path, double default_fps = kDefaultFps) {
  detail::YamlKeys keys(path);
  Settings s;
  s.source = path;
  CameraCalibration& cam = s.camera;

  bool v1 = false;
  if (const auto version = keys.opt_string("File.version")) {
    if (*version != "1.0") keys.fail("File.version", "only \"1.0\" is known, found \"" + *version + "\"");
    v1 = true;
  }
  const std::string p = v1 ? "Camera1." : "Camera.";  // prefix of the intrinsics
  const std::string hint = v1 ? " (File.version 1.0 names intrinsics Camera1.*)"
                              : " (files without File.version name intrinsics Camera.*)";

  const std::string type = keys.opt_string("Camera.type").value_or("PinHole");
  if (type == "PinHole") {
    cam.model = CameraCalibration::Model::pinhole_radtan;
  } else if (type == "KannalaBrandt8") {
    cam.model = CameraCalibration::Model::kannala_brandt;
  } else {
    keys.fail("Camera.type", "expected \"PinHole\" or \"KannalaBrandt8\", found \"" + type + "\"");
  }

  cam.fx = keys.number(p + "fx", true, hint);
  cam.fy = keys.number(p + "fy", true, hint);
  cam.cx = keys.number(p + "cx", false, hint);
  cam.cy = keys.number(p + "cy", false, hint);
  if (cam.model == CameraCalibration::Model::pinhole_radtan) {
    if (keys.has(p + "k1")) {
      for (const char* k : {"k1", "k2", "p1", "p2"}) cam.distortion.push_back(keys.number(p + k));
      if (const auto k3 = keys.opt_number(p + "k3")) cam.distortion.push_back(*k3);
    } else {
      for (const char* k : {"k2", "p1", "p2", "k3"}) {
        if (keys.has(p + k)) keys.fail(p + k, "given without " + p + "k1");
      }
    }
  } else {
    for (const char* k : {"k1", "k2", "k3", "k4"}) cam.distortion.push_back(keys.number(p + k));
  }

  constexpr int kMaxSide = 1 << 16;
  // ORB-SLAM2-era files (e.g. TUM1.yaml) have no size: 0 means "take it from the first image".
  cam.width = keys.opt_integer("Camera.width", 1, kMaxSide).value_or(0);
  cam.height = keys.opt_integer("Camera.height", 1, kMaxSide).value_or(0);
  if ((cam.width == 0) != (cam.height == 0)) {
    keys.fail(cam.width == 0 ? "Camera.width" : "Camera.height", "Camera.width and Camera.height go together");
  }
  cam.new_width = keys.opt_integer("Camera.newWidth", 1, kMaxSide);
  cam.new_height = keys.opt_integer("Camera.newHeight", 1, kMaxSide);
  if (cam.new_width.has_value() != cam.new_height.has_value()) {
    keys.fail(cam.new_width ? "Camera.newHeight" : "Camera.newWidth", "Camera.newWidth and Camera.newHeight go together");
  }
  cam.fps = keys.opt_number("Camera.fps", true).value_or(default_fps);
  cam.rgb = keys.opt_integer("Camera.RGB", 0, 1).value_or(1) == 1;

  OrbExtractorSettings& orb = s.orb;
  orb.n_features = keys.opt_integer("ORBextractor.nFeatures", 1, 1 << 20).value_or(orb.n_features);
  orb.scale_factor = keys.opt_number("ORBextractor.scaleFactor", true).value_or(orb.scale_factor);
  if (!(orb.scale_factor > 1.0)) {
    keys.fail("ORBextractor.scaleFactor", "expected a number > 1, found " + detail::YamlKeys::format(orb.scale_factor));
  }
  orb.n_levels = keys.opt_integer("ORBextractor.nLevels", 1, 32).value_or(orb.n_levels);
  orb.ini_th_fast = keys.opt_integer("ORBextractor.iniThFAST", 1, 255).value_or(orb.ini_th_fast);
  orb.min_th_fast = keys.opt_integer("ORBextractor.minThFAST", 1, 255).value_or(orb.min_th_fast);
  if (orb.min_th_fast > orb.ini_th_fast) {
    keys.fail("ORBextractor.minThFAST", "must not exceed ORBextractor.iniThFAST (" +
                                            std::to_string(orb.ini_th_fast) + ")");
  }

  const bool has_tbc = keys.has("Tbc");
  const bool has_tbc1 = keys.has("IMU.T_b_c1");
  if (has_tbc && has_tbc1) keys.fail("IMU.T_b_c1", "given together with Tbc; keep one");
  s.T_body_cam = keys.opt_rigid_transform(has_tbc ? "Tbc" : "IMU.T_b_c1");

  for (const std::string& key : keys.unused_keys()) {
    if (key.rfind("Viewer.", 0) == 0) continue;  // the viewer keys are accepted silently
    if (key.rfind("Sim.", 0) == 0) continue;     // flowslam's generator records its parameters under Sim.*
    if (detail::is_known_unused_orbslam3_key(key)) {
      s.warnings.push_back(path.string() + ": key '" + key + "' is an ORB-SLAM3 key that flowslam's monocular "
                           "pipeline does not use; ignored");
    } else {
      s.warnings.push_back(path.string() + ": unknown key '" + key + "'; ignored");
    }
  }
  return s;
}

/// Writes `s` as an ORB-SLAM3 `File.version: "1.0"` settings file that read_settings reads back equal
/// (numbers are written with std::to_chars' shortest round-trip text). Throws flowslam::Error when the file
/// cannot be written or `s` is not writable as such (bad distortion size, non-positive focal length...).
inline void write_settings(const std::filesystem::path& path, const Settings& s) {
  const CameraCalibration& c = s.camera;
  const bool kb = c.model == CameraCalibration::Model::kannala_brandt;
  const auto bad = [&](const std::string& what) {
    throw Error("write_settings('" + path.string() + "'): " + what);
  };
  if (kb ? c.distortion.size() != 4 : !(c.distortion.empty() || c.distortion.size() == 4 || c.distortion.size() == 5)) {
    bad(kb ? "KannalaBrandt8 needs 4 distortion coefficients" : "PinHole takes 0, 4 or 5 distortion coefficients");
  }
  if (!(c.fx > 0 && c.fy > 0 && std::isfinite(c.fx) && std::isfinite(c.fy) && std::isfinite(c.cx) &&
        std::isfinite(c.cy) && c.fps > 0 && std::isfinite(c.fps))) {
    bad("fx, fy and fps must be finite and > 0, cx and cy finite");
  }
  if (c.width <= 0 || c.height <= 0) bad("width and height must be > 0");
  if (c.new_width.has_value() != c.new_height.has_value()) bad("new_width and new_height go together");

  std::ostringstream os;
  const auto real = [&](const std::string& key, double v) { os << key << ": " << detail::format_yaml_real(v) << "\n"; };
  os << "%YAML:1.0\n";
  os << "# ORB-SLAM3 settings (File.version 1.0), written by flowslam\n";
  os << "File.version: \"1.0\"\n\n";
  os << "Camera.type: \"" << (kb ? "KannalaBrandt8" : "PinHole") << "\"\n";
  real("Camera1.fx", c.fx);
  real("Camera1.fy", c.fy);
  real("Camera1.cx", c.cx);
  real("Camera1.cy", c.cy);
  static constexpr const char* kRadTan[] = {"k1", "k2", "p1", "p2", "k3"};
  static constexpr const char* kKb[] = {"k1", "k2", "k3", "k4"};
  for (std::size_t i = 0; i < c.distortion.size(); ++i) {
    if (!std::isfinite(c.distortion[i])) bad("distortion coefficients must be finite");
    real(std::string("Camera1.") + (kb ? kKb[i] : kRadTan[i]), c.distortion[i]);
  }
  os << "Camera.width: " << c.width << "\n";
  os << "Camera.height: " << c.height << "\n";
  if (c.new_width) os << "Camera.newWidth: " << *c.new_width << "\nCamera.newHeight: " << *c.new_height << "\n";
  real("Camera.fps", c.fps);
  os << "Camera.RGB: " << (c.rgb ? 1 : 0) << "\n\n";
  if (s.T_body_cam) {
    const Mat4d T = s.T_body_cam->matrix();
    os << "IMU.T_b_c1: !!opencv-matrix\n   rows: 4\n   cols: 4\n   dt: d\n   data: [";
    for (int r = 0; r < 4; ++r) {
      for (int col = 0; col < 4; ++col) os << (r + col ? ", " : "") << detail::format_yaml_real(T(r, col));
    }
    os << "]\n\n";
  }
  os << "ORBextractor.nFeatures: " << s.orb.n_features << "\n";
  real("ORBextractor.scaleFactor", s.orb.scale_factor);
  os << "ORBextractor.nLevels: " << s.orb.n_levels << "\n";
  os << "ORBextractor.iniThFAST: " << s.orb.ini_th_fast << "\n";
  os << "ORBextractor.minThFAST: " << s.orb.min_th_fast << "\n";

  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error("cannot open '" + path.string() + "' for writing");
  out << os.str();
  out.close();
  if (!out) throw Error("error while writing '" + path.string() + "'");
}

FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: open any supported sequence by format name or by detecting its layout.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/io/dataset/concepts.hpp"
#include "flowslam/io/dataset/euroc.hpp"
#include "flowslam/io/dataset/image_folder.hpp"
#include "flowslam/io/dataset/kitti.hpp"
#include "flowslam/io/dataset/tartanair.hpp"
#include "flowslam/io/dataset/tum.hpp"
#include "flowslam/io/dataset/uzh_fpv.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// The sequence layouts flowslam reads.
enum class DatasetFormat { tartanair, euroc, tum, kitti, uzh_fpv, image_folder };

/// The format's name as open_dataset takes it: "tartanair", "euroc", "tum", "kitti", "uzh_fpv", "image_folder".
[[nodiscard]] constexpr std::string_view to_string(DatasetFormat f) noexcept {
  switch (f) {
    case DatasetFormat::tartanair: return "tartanair";
    case DatasetFormat::euroc: return "euroc";
    case DatasetFormat::tum: return "tum";
    case DatasetFormat::kitti: return "kitti";
    case DatasetFormat::uzh_fpv: return "uzh_fpv";
    case DatasetFormat::image_folder: return "image_folder";
  }
  return "?";
}

/// The format named `name` (see to_string; "images" is accepted for image_folder), or nullopt.
[[nodiscard]] inline std::optional<DatasetFormat> parse_dataset_format(std::string_view name) noexcept {
  for (const auto f : {DatasetFormat::tartanair, DatasetFormat::euroc, DatasetFormat::tum, DatasetFormat::kitti,
                       DatasetFormat::uzh_fpv, DatasetFormat::image_folder}) {
    if (name == to_string(f)) return f;
  }
  if (name == "images") return DatasetFormat::image_folder;
  return std::nullopt;
}

/// Tells a sequence's format by its layout, first match wins:
/// `mav0/cam0/data.csv` (or `cam0/data.csv`) → euroc; `image_left/` → tartanair; `rgb.txt` → tum;
/// `image_0/` + `times.txt` → kitti; `left_images.txt` → uzh_fpv; any png/jpg in the folder → image_folder.
/// Throws flowslam::Error naming the folder when nothing matches.
[[nodiscard]] inline DatasetFormat detect_dataset_format(const std::filesystem::path& root) {
  detail::require_directory(root, "dataset");
  std::error_code ec;
  const auto is_file = [&](const std::filesystem::path& p) { return std::filesystem::is_regular_file(p, ec); };
  const auto is_dir = [&](const std::filesystem::path& p) { return std::filesystem::is_directory(p, ec); };
  if (is_file(root / "mav0" / "cam0" / "data.csv") || is_file(root / "cam0" / "data.csv")) return DatasetFormat::euroc;
  if (is_dir(root / "image_left")) return DatasetFormat::tartanair;
  if (is_file(root / "rgb.txt")) return DatasetFormat::tum;
  if (is_dir(root / "image_0") && is_file(root / "times.txt")) return DatasetFormat::kitti;
  if (is_file(root / "left_images.txt")) return DatasetFormat::uzh_fpv;
  for (const auto& e : std::filesystem::directory_iterator(root)) {
    const std::string ext = detail::lower_extension(e.path());
    if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg")) return DatasetFormat::image_folder;
  }
  throw Error("cannot tell the dataset format of '" + root.string() +
              "': no mav0/cam0/data.csv (EuRoC), image_left/ (TartanAir), rgb.txt (TUM), image_0/ + times.txt "
              "(KITTI), left_images.txt (UZH-FPV) or images (image folder)");
}

/// Any one of the readers, behind the Dataset interface (a std::variant: no virtual calls, no heap).
class AnyDataset {
 public:
  using Variant = std::variant<TartanAirDataset, EurocDataset, TumDataset, KittiDataset, UzhFpvDataset,
                               ImageFolderDataset>;

  explicit AnyDataset(Variant v) : v_(std::move(v)) {}

  [[nodiscard]] const std::vector<FrameRecord>& frames() const noexcept { return base().frames(); }
  [[nodiscard]] const CameraCalibration& camera() const noexcept { return base().camera(); }
  [[nodiscard]] const Settings& settings() const noexcept { return base().settings(); }
  [[nodiscard]] const std::string& name() const noexcept { return base().name(); }
  [[nodiscard]] std::size_t size() const noexcept { return base().size(); }
  [[nodiscard]] const std::filesystem::path& root() const noexcept { return base().root(); }
  [[nodiscard]] const std::vector<std::string>& warnings() const noexcept { return base().warnings(); }
  [[nodiscard]] bool has_ground_truth() const noexcept { return base().has_ground_truth(); }
  [[nodiscard]] cv::Mat load_image(std::size_t i) const { return base().load_image(i); }
  [[nodiscard]] DatasetFormat format() const noexcept { return static_cast<DatasetFormat>(v_.index()); }
  /// The concrete reader, for format-specific needs (std::get / std::visit).
  [[nodiscard]] const Variant& variant() const noexcept { return v_; }

 private:
  [[nodiscard]] const detail::SequenceBase& base() const noexcept {
    return std::visit([](const auto& d) -> const detail::SequenceBase& { return d; }, v_);
  }
  Variant v_;
};

static_assert(Dataset<AnyDataset>);
namespace detail {
template <DatasetFormat F, typename Reader>
inline constexpr bool kVariantSlot =
    std::is_same_v<std::variant_alternative_t<static_cast<std::size_t>(F), AnyDataset::Variant>, Reader>;
}  // namespace detail
static_assert(std::variant_size_v<AnyDataset::Variant> == 6 &&
                  detail::kVariantSlot<DatasetFormat::tartanair, TartanAirDataset> &&
                  detail::kVariantSlot<DatasetFormat::euroc, EurocDataset> &&
                  detail::kVariantSlot<DatasetFormat::tum, TumDataset> &&
                  detail::kVariantSlot<DatasetFormat::kitti, KittiDataset> &&
                  detail::kVariantSlot<DatasetFormat::uzh_fpv, UzhFpvDataset> &&
                  detail::kVariantSlot<DatasetFormat::image_folder, ImageFolderDataset>,
              "AnyDataset::Variant must list the readers in DatasetFormat order (format() relies on it)");

/// Opens the sequence at `root`. `format` is a to_string(DatasetFormat) name, or "auto" to use
/// detect_dataset_format. `settings` is an ORB-SLAM3 settings file; without one each reader uses
/// root/sequence.yaml if present, else its format's own calibration (see each reader).
[[nodiscard]] inline AnyDataset open_dataset(const std::filesystem::path& root, std::string_view format = "auto",
                                             const std::optional<std::filesystem::path>& settings = std::nullopt) {
  DatasetFormat f{};
  if (format == "auto") {
    f = detect_dataset_format(root);
  } else if (const auto parsed = parse_dataset_format(format)) {
    f = *parsed;
  } else {
    throw Error("unknown dataset format '" + std::string(format) +
                "' (expected auto, tartanair, euroc, tum, kitti, uzh_fpv or image_folder)");
  }
  switch (f) {
    case DatasetFormat::tartanair: return AnyDataset(TartanAirDataset(root, settings));
    case DatasetFormat::euroc: return AnyDataset(EurocDataset(root, settings));
    case DatasetFormat::tum: return AnyDataset(TumDataset(root, settings));
    case DatasetFormat::kitti: return AnyDataset(KittiDataset(root, settings));
    case DatasetFormat::uzh_fpv: return AnyDataset(UzhFpvDataset(root, settings));
    case DatasetFormat::image_folder: return AnyDataset(ImageFolderDataset(root, settings));
  }
  throw Error("unknown dataset format");
}

FLOWSLAM_END_NAMESPACE

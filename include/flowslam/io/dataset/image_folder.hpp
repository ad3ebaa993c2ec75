// SPDX-License-Identifier: BSD-3-Clause
// flowslam/io/dataset: a plain folder of images (png/jpg), evenly spaced in time, no ground truth.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "flowslam/core/error.hpp"
#include "flowslam/io/dataset/concepts.hpp"
#include "flowslam/io/dataset/detail/sequence.hpp"
#include "flowslam/io/settings.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A folder of images: every *.png, *.jpg, *.jpeg (any case) in it, sorted by file name; t_i = i / fps with fps =
/// `Camera.fps` (kDefaultFps when the file gives none). The camera comes from the settings file, explicit or
/// root/sequence.yaml, and is required: no default intrinsics are guessed for an unknown camera. The image size
/// comes from the first image when the settings do not give it.
class ImageFolderDataset : public detail::SequenceBase {
 public:
  explicit ImageFolderDataset(const std::filesystem::path& root,
                              const std::optional<std::filesystem::path>& settings_path = std::nullopt) {
    detail::require_directory(root, "image folder");
    root_ = root;
    name_ = "images:" + detail::folder_name(root);
    const auto sp = detail::resolve_settings_path(root, settings_path);
    if (!sp) {
      throw Error("image folder '" + root.string() + "': a settings file with the camera calibration is required; "
                  "pass one or put sequence.yaml in the folder");
    }
    settings_ = read_settings(*sp);
    adopt_settings_warnings();
    const auto images = detail::list_images(root);
    for (std::size_t i = 0; i < images.size(); ++i) {
      frames_.push_back(FrameRecord{i, detail::frame_time_from_fps(i, settings_.camera.fps), images[i], std::nullopt});
    }
    fill_image_size_from_first_frame();
  }
};

static_assert(Dataset<ImageFolderDataset>);

FLOWSLAM_END_NAMESPACE

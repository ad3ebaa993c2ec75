// SPDX-License-Identifier: BSD-3-Clause
// The TartanAir reader on the real 189-frame hospital P000 sequence in ../shared/data.
#include <catch2/catch.hpp>

#include <fstream>
#include <string>

#include "flowslam/io/dataset/open_dataset.hpp"
#include "flowslam/io/detail/parse.hpp"
#include "support/data.hpp"

using namespace flowslam;

TEST_CASE("TartanAir hospital P000: 189 frames with poses, images load", "[io][dataset][tartanair][data]") {
  FLOWSLAM_REQUIRE_DATA(root, "tartanair_hospital_P000_189");
  const AnyDataset d = open_dataset(root);
  REQUIRE(d.format() == DatasetFormat::tartanair);
  REQUIRE(d.size() == 189);
  CHECK(d.camera().fx == 320.0);
  CHECK((d.camera().width == 640 && d.camera().height == 480));
  CHECK(d.frames().front().image_path.filename() == "000000_left.png");
  CHECK(d.frames().back().image_path.filename() == "000188_left.png");
  CHECK(d.frames().back().t_ns == 18'800'000'000LL);  // 188 / 10 Hz
  double path_length = 0.0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    REQUIRE(d.frames()[i].T_world_cam.has_value());
    if (i > 0) path_length += (d.frames()[i].T_world_cam->translation() - d.frames()[i - 1].T_world_cam->translation()).norm();
  }
  // The data README: path length 14.57 m (rotation-free, so it checks the parsing, not the frame change).
  CHECK(path_length == Approx(14.57).margin(0.01));

  // First line of pose_left.txt, permuted by hand: t' = (ty, tz, tx).
  std::ifstream in(root / "pose_left.txt");
  std::string line;
  std::getline(in, line);
  const auto f = detail::split_fields(line);
  REQUIRE(f.size() == 7);
  const Vec3d t0 = d.frames()[0].T_world_cam->translation();
  CHECK(t0.x() == *detail::parse_finite_double(f[1]));
  CHECK(t0.y() == *detail::parse_finite_double(f[2]));
  CHECK(t0.z() == *detail::parse_finite_double(f[0]));

  const cv::Mat img = d.load_image(100);
  CHECK(img.type() == CV_8UC1);
  CHECK((img.cols == 640 && img.rows == 480));
  cv::Scalar mean, stddev;
  cv::meanStdDev(img, mean, stddev);
  CHECK(stddev[0] > 5.0);  // a real picture, not a blank
}

// SPDX-License-Identifier: BSD-3-Clause
// Tests of the camera models: round trips, Jacobians (numeric and Jet), OpenCV agreement, domains.
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/LU>
#include <catch2/catch.hpp>
#include <ceres/jet.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "flowslam/geometry/camera/camera_variant.hpp"
#include "flowslam/geometry/camera/concepts.hpp"
#include "flowslam/geometry/camera/kannala_brandt.hpp"
#include "flowslam/geometry/camera/pinhole_radtan.hpp"

using namespace flowslam;

namespace {

// ---- example cameras ----------------------------------------------------------------------------------
template <typename C> std::vector<C> example_cameras();

template <> std::vector<PinholeRadtan> example_cameras<PinholeRadtan>() {
  return {
      // plain pinhole (TartanAir)
      PinholeRadtan(640, 480, 320.0, 320.0, 320.0, 240.0),
      // ORB-SLAM3 Examples/Monocular/EuRoC.yaml
      PinholeRadtan(752, 480, 458.654, 457.296, 367.215, 248.375,
                    {.k1 = -0.28340811, .k2 = 0.07395907, .p1 = 0.00019359, .p2 = 1.76187114e-05}),
      // ORB-SLAM3 Examples/Monocular/TUM1.yaml (with k3)
      PinholeRadtan(640, 480, 517.306408, 516.469215, 318.643040, 255.313989,
                    {.k1 = 0.262383, .k2 = -0.953104, .p1 = -0.005358, .p2 = 0.002628, .k3 = 1.163314}),
      // strong barrel distortion with tangential terms: ~90 px displacement at the corners
      PinholeRadtan(640, 480, 400.0, 410.0, 330.0, 235.0,
                    {.k1 = -0.38, .k2 = 0.16, .p1 = 0.002, .p2 = -0.0015, .k3 = -0.025}),
  };
}

template <> std::vector<KannalaBrandt> example_cameras<KannalaBrandt>() {
  return {
      // ORB-SLAM3 Examples/Monocular/TUM-VI.yaml (KannalaBrandt8, 512×512, ~190° lens)
      KannalaBrandt(512, 512, 190.978477, 190.973307, 254.931706, 256.897442,
                    {.k1 = 0.0034823894022493434, .k2 = 0.0007150348452162257, .k3 = -0.0020532361418706202,
                     .k4 = 0.00020293673591811182}),
      // EuRoC cam0 fitted with the equidistant model (ORB-SLAM3 EuRoC_fisheye-like), stronger terms
      KannalaBrandt(752, 480, 355.0, 354.0, 371.0, 245.0, {.k1 = -0.04, .k2 = 0.012, .k3 = -0.006, .k4 = 0.001}),
      KannalaBrandt(640, 480, 300.0, 300.0, 320.0, 240.0),  // pure equidistant
  };
}

/// Pixels on a grid over the whole image, borders and corners included.
std::vector<Vec2d> image_grid(int width, int height, int n = 21) {
  std::vector<Vec2d> px;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      px.emplace_back((width - 1) * double(i) / (n - 1), (height - 1) * double(j) / (n - 1));
  return px;
}

/// Random points in front of the camera, seen inside the image, at depths in [0.3, 20].
template <typename C>
std::vector<Vec3d> random_points_in_view(const C& cam, int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, cam.width() - 1.0), v(0.0, cam.height() - 1.0), depth(0.3, 20.0);
  std::vector<Vec3d> pts;
  while (static_cast<int>(pts.size()) < n) {
    const auto b = cam.unproject(Vec2d(u(rng), v(rng)));
    REQUIRE(b.has_value());
    pts.push_back(depth(rng) * *b);
  }
  return pts;
}

template <typename C>
cv::Mat cv_K(const C& cam) {
  const Mat3d K = cam.K();
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = K(r, c);
  return m;
}

cv::Mat cv_dist(const PinholeRadtan& cam) {
  return (cv::Mat_<double>(1, 5) << cam.k1(), cam.k2(), cam.p1(), cam.p2(), cam.k3());
}
cv::Mat cv_dist(const KannalaBrandt& cam) {
  return (cv::Mat_<double>(1, 4) << cam.k1(), cam.k2(), cam.k3(), cam.k4());
}

std::vector<cv::Point2d> to_cv(const std::vector<Vec2d>& v) {
  std::vector<cv::Point2d> out;
  for (const auto& p : v) out.emplace_back(p.x(), p.y());
  return out;
}

}  // namespace

// ---- concept --------------------------------------------------------------------------------------------
TEST_CASE("camera models satisfy CameraModel and other types do not", "[geometry][camera]") {
  STATIC_REQUIRE(CameraModel<PinholeRadtan>);
  STATIC_REQUIRE(CameraModel<KannalaBrandt>);
  STATIC_REQUIRE_FALSE(CameraModel<AnyCamera>);  // kNumParams is a run-time value there
  STATIC_REQUIRE_FALSE(CameraModel<int>);
  STATIC_REQUIRE(PinholeRadtan::kNumParams == 9);
  STATIC_REQUIRE(KannalaBrandt::kNumParams == 8);
  STATIC_REQUIRE(PinholeRadtan::name() == "PinHole");
  STATIC_REQUIRE(KannalaBrandt::name() == "KannalaBrandt8");
}

// ---- round trips --------------------------------------------------------------------------------------
TEMPLATE_TEST_CASE("unproject then project returns the pixel over the whole image", "[geometry][camera]",
                   PinholeRadtan, KannalaBrandt) {
  for (const TestType& cam : example_cameras<TestType>()) {
    double max_err = 0.0;
    for (const Vec2d& px : image_grid(cam.width(), cam.height())) {
      const auto b = cam.unproject(px);
      REQUIRE(b.has_value());
      CHECK(b->norm() == Approx(1.0).margin(1e-14));
      for (const double depth : {0.1, 1.0, 37.0}) {
        const Vec3d p_cam = depth * *b;
        const auto back = cam.project_checked(p_cam);
        REQUIRE(back.has_value());
        max_err = std::max(max_err, (*back - px).norm());
      }
    }
    INFO(cam.name() << " fx=" << cam.fx());
    CHECK(max_err < 1e-8);
  }
}

TEMPLATE_TEST_CASE("project then unproject returns the bearing", "[geometry][camera]", PinholeRadtan,
                   KannalaBrandt) {
  std::mt19937 rng(7);
  for (const TestType& cam : example_cameras<TestType>()) {
    for (const Vec3d& p : random_points_in_view(cam, 200, rng)) {
      const auto b = cam.unproject(cam.template project<double>(p));
      REQUIRE(b.has_value());
      CHECK((*b - p.normalized()).norm() < 1e-11);
    }
  }
}

TEST_CASE("Kannala-Brandt unprojects rays beyond 90 degrees", "[geometry][camera]") {
  const KannalaBrandt cam = example_cameras<KannalaBrandt>()[0];  // TUM-VI, ~190° field of view
  REQUIRE(cam.max_theta() > 2.0);
  const Vec3d p_cam = Vec3d(std::sin(1.7), 0.0, std::cos(1.7)) * 3.0;  // 97° off axis, z < 0
  const auto px = cam.project_checked(p_cam);
  REQUIRE(px.has_value());
  const auto b = cam.unproject(*px);
  REQUIRE(b.has_value());
  CHECK(b->z() < 0.0);
  CHECK((*b - p_cam.normalized()).norm() < 1e-12);
  // ...but there is no ideal-pinhole pixel for it.
  const auto und = cam.undistort_points({*px});
  CHECK(std::isnan(und[0].x()));
}

// ---- valid domain ---------------------------------------------------------------------------------------
TEST_CASE("radial-tangential domain ends where the distortion folds back", "[geometry][camera]") {
  // r (1 − 0.5 r²) is increasing for r < sqrt(2/3) only.
  const PinholeRadtan cam(640, 480, 300.0, 300.0, 320.0, 240.0, {.k1 = -0.5});
  CHECK(cam.max_normalized_radius() == Approx(std::sqrt(2.0 / 3.0)).epsilon(1e-12));
  CHECK(cam.project_checked(Vec3d(0.8, 0.0, 1.0)).has_value());
  CHECK_FALSE(cam.project_checked(Vec3d(0.83, 0.0, 1.0)).has_value());
  CHECK_FALSE(cam.project_checked(Vec3d(0.1, 0.1, -1.0)).has_value());  // behind the camera
  CHECK_FALSE(cam.project_checked(Vec3d(0.1, 0.1, 0.0)).has_value());
  // The largest distorted radius is r_max (1 − 0.5 r_max²) = 0.5443; pixels beyond it have no pre-image.
  const double d_max = std::sqrt(2.0 / 3.0) * (1.0 - 1.0 / 3.0);
  CHECK(cam.unproject(Vec2d(320.0 + 300.0 * (d_max - 0.01), 240.0)).has_value());
  CHECK_FALSE(cam.unproject(Vec2d(320.0 + 300.0 * (d_max + 0.01), 240.0)).has_value());
  CHECK(std::isnan(cam.undistort_points({Vec2d(320.0 + 300.0 * (d_max + 0.01), 240.0)})[0].x()));
  // Monotone distortion: no bound.
  CHECK(std::isinf(example_cameras<PinholeRadtan>()[1].max_normalized_radius()));
  CHECK(std::isinf(example_cameras<PinholeRadtan>()[0].max_normalized_radius()));
}

TEST_CASE("Kannala-Brandt domain ends where theta_d stops increasing", "[geometry][camera]") {
  // θ (1 − 0.1 θ²) is increasing for θ < sqrt(1/0.3).
  const KannalaBrandt cam(640, 480, 300.0, 300.0, 320.0, 240.0, {.k1 = -0.1});
  CHECK(cam.max_theta() == Approx(std::sqrt(1.0 / 0.3)).epsilon(1e-12));
  CHECK(cam.project_checked(Vec3d(std::sin(1.8), 0.0, std::cos(1.8))).has_value());
  CHECK_FALSE(cam.project_checked(Vec3d(std::sin(1.85), 0.0, std::cos(1.85))).has_value());
  CHECK_FALSE(cam.project_checked(Vec3d::Zero()).has_value());
  CHECK(example_cameras<KannalaBrandt>()[2].max_theta() == Approx(M_PI));
  // The optical axis: θ_d / r → 1 / z.
  const auto on_axis = cam.project_checked(Vec3d(0.0, 0.0, 2.0));
  REQUIRE(on_axis.has_value());
  CHECK((*on_axis - Vec2d(320.0, 240.0)).norm() == 0.0);
  CHECK((*cam.unproject(Vec2d(320.0, 240.0)) - Vec3d::UnitZ()).norm() == 0.0);
}

// ---- Jacobians ------------------------------------------------------------------------------------------
TEMPLATE_TEST_CASE("analytic Jacobians match central differences", "[geometry][camera]", PinholeRadtan,
                   KannalaBrandt) {
  constexpr int kN = TestType::kNumParams;
  std::mt19937 rng(11);
  for (const TestType& cam : example_cameras<TestType>()) {
    auto points = random_points_in_view(cam, 60, rng);
    points.emplace_back(0.0, 0.0, 2.0);    // on the optical axis
    points.emplace_back(1e-7, -2e-7, 1.5);  // next to it
    for (const Vec3d& p : points) {
      Mat<double, 2, 3> J_pix_pcam;
      Mat<double, 2, kN> J_pix_params;
      const Vec2d px = cam.project(p, J_pix_pcam, &J_pix_params);
      CHECK((px - cam.template project<double>(p)).norm() < 1e-10);

      Mat<double, 2, 3> J_num;
      for (int i = 0; i < 3; ++i) {
        const double h = 1e-6 * std::max(1.0, p.norm());
        Vec3d a = p, b = p;
        a[i] += h;
        b[i] -= h;
        J_num.col(i) = (cam.template project<double>(a) - cam.template project<double>(b)) / (2.0 * h);
      }
      INFO(cam.name() << " p=" << p.transpose());
      CHECK((J_pix_pcam - J_num).norm() <= 1e-6 * std::max(1.0, J_num.norm()));

      Mat<double, 2, kN> J_num_params;
      for (int i = 0; i < kN; ++i) {
        const double h = 1e-6 * std::max(1.0, std::abs(cam.params()[i]));
        typename TestType::Params a = cam.params(), b = cam.params();
        a[i] += h;
        b[i] -= h;
        J_num_params.col(i) = (TestType(cam.width(), cam.height(), a).template project<double>(p) -
                               TestType(cam.width(), cam.height(), b).template project<double>(p)) /
                              (2.0 * h);
      }
      CHECK((J_pix_params - J_num_params).norm() <= 1e-6 * std::max(1.0, J_num_params.norm()));
    }
  }
}

TEMPLATE_TEST_CASE("ceres::Jet flows through project and gives the analytic Jacobian", "[geometry][camera]",
                   PinholeRadtan, KannalaBrandt) {
  using Jet = ceres::Jet<double, 3>;
  std::mt19937 rng(13);
  for (const TestType& cam : example_cameras<TestType>()) {
    auto points = random_points_in_view(cam, 40, rng);
    points.emplace_back(0.0, 0.0, 2.0);
    for (const Vec3d& p : points) {
      const Vec3<Jet> p_jet(Jet(p.x(), 0), Jet(p.y(), 1), Jet(p.z(), 2));
      const Vec2<Jet> px_jet = cam.template project<Jet>(p_jet);
      Mat<double, 2, 3> J_pix_pcam;
      const Vec2d px = cam.project(p, J_pix_pcam);
      Mat<double, 2, 3> J_jet;
      J_jet.row(0) = px_jet.x().v.transpose();
      J_jet.row(1) = px_jet.y().v.transpose();
      CHECK(std::abs(px_jet.x().a - px.x()) < 1e-12);
      CHECK(std::abs(px_jet.y().a - px.y()) < 1e-12);
      CHECK((J_jet - J_pix_pcam).norm() <= 1e-10 * std::max(1.0, J_pix_pcam.norm()));
    }
  }
}

// ---- OpenCV agreement ------------------------------------------------------------------------------------
TEST_CASE("PinholeRadtan agrees with cv::projectPoints", "[geometry][camera][opencv]") {
  std::mt19937 rng(17);
  for (const PinholeRadtan& cam : example_cameras<PinholeRadtan>()) {
    const auto points = random_points_in_view(cam, 300, rng);
    std::vector<cv::Point3d> cv_points;
    for (const auto& p : points) cv_points.emplace_back(p.x(), p.y(), p.z());
    std::vector<cv::Point2d> cv_pixels;
    cv::projectPoints(cv_points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv_K(cam), cv_dist(cam), cv_pixels);
    double max_err = 0.0;
    for (std::size_t i = 0; i < points.size(); ++i)
      max_err = std::max(max_err, (cam.project<double>(points[i]) - Vec2d(cv_pixels[i].x, cv_pixels[i].y)).norm());
    CHECK(max_err < 1e-9);
  }
}

TEST_CASE("KannalaBrandt agrees with cv::fisheye::projectPoints", "[geometry][camera][opencv]") {
  std::mt19937 rng(19);
  for (const KannalaBrandt& cam : example_cameras<KannalaBrandt>()) {
    // OpenCV's fisheye computes θ = atan(r / z), which folds rays beyond 90° back: compare z > 0 only.
    std::vector<Vec3d> points;
    for (const Vec3d& p : random_points_in_view(cam, 300, rng))
      if (p.z() > 0.0) points.push_back(p);
    REQUIRE(points.size() > 150);
    std::vector<cv::Point3d> cv_points;
    for (const auto& p : points) cv_points.emplace_back(p.x(), p.y(), p.z());
    std::vector<cv::Point2d> cv_pixels;
    cv::fisheye::projectPoints(cv_points, cv_pixels, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv_K(cam),
                               cv_dist(cam));
    double max_err = 0.0;
    for (std::size_t i = 0; i < points.size(); ++i)
      max_err = std::max(max_err, (cam.project<double>(points[i]) - Vec2d(cv_pixels[i].x, cv_pixels[i].y)).norm());
    CHECK(max_err < 1e-9);
  }
}

TEST_CASE("PinholeRadtan::undistort_points agrees with cv::undistortPoints(P = K)", "[geometry][camera][opencv]") {
  for (const PinholeRadtan& cam : example_cameras<PinholeRadtan>()) {
    const auto pixels = image_grid(cam.width(), cam.height());
    const auto ours = cam.undistort_points(pixels);
    REQUIRE(ours.size() == pixels.size());
    // Converged OpenCV (its iterative overload, run to convergence) must agree to well below a micro-pixel.
    std::vector<cv::Point2d> cv_conv;
    cv::undistortPoints(to_cv(pixels), cv_conv, cv_K(cam), cv_dist(cam), cv::noArray(), cv_K(cam),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 500, 1e-15));
    // OpenCV's default (5 fixed-point iterations, what ORB-SLAM3 calls) is close but not converged.
    std::vector<cv::Point2d> cv_default;
    cv::undistortPoints(to_cv(pixels), cv_default, cv_K(cam), cv_dist(cam), cv::noArray(), cv_K(cam));
    double err_conv = 0.0, err_default = 0.0, redistort_ours = 0.0, redistort_default = 0.0;
    const Mat3d Kinv = cam.K().inverse();
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      REQUIRE(ours[i].allFinite());
      err_conv = std::max(err_conv, (ours[i] - Vec2d(cv_conv[i].x, cv_conv[i].y)).norm());
      err_default = std::max(err_default, (ours[i] - Vec2d(cv_default[i].x, cv_default[i].y)).norm());
      // Re-distorting the undistorted pixel must give the raw pixel back.
      const Vec3d ray_ours = Kinv * Vec3d(ours[i].x(), ours[i].y(), 1.0);
      const Vec3d ray_default = Kinv * Vec3d(cv_default[i].x, cv_default[i].y, 1.0);
      redistort_ours = std::max(redistort_ours, (cam.project<double>(ray_ours) - pixels[i]).norm());
      redistort_default = std::max(redistort_default, (cam.project<double>(ray_default) - pixels[i]).norm());
    }
    INFO(cam.name() << " fx=" << cam.fx() << " k1=" << cam.k1() << " default-vs-ours=" << err_default
                    << " px, re-distortion error default=" << redistort_default);
    CHECK(err_conv < 1e-6);
    CHECK(redistort_ours < 1e-8);
    CHECK(redistort_ours <= redistort_default + 1e-12);
    CHECK(err_default < 2.0);
  }
}

TEST_CASE("KannalaBrandt::undistort_points agrees with cv::fisheye::undistortPoints(P = K)",
          "[geometry][camera][opencv]") {
  for (const KannalaBrandt& cam : example_cameras<KannalaBrandt>()) {
    // Keep to rays below ~80°, where the ideal pinhole is well conditioned.
    std::vector<Vec2d> pixels;
    for (const Vec2d& px : image_grid(cam.width(), cam.height()))
      if (cam.unproject(px)->z() > std::cos(80.0 * M_PI / 180.0)) pixels.push_back(px);
    REQUIRE(pixels.size() > 100);
    const auto ours = cam.undistort_points(pixels);
    std::vector<cv::Point2d> cv_und;
    cv::fisheye::undistortPoints(to_cv(pixels), cv_und, cv_K(cam), cv_dist(cam), cv::noArray(), cv_K(cam),
                                 cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
    double max_rel = 0.0;
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      const Vec2d theirs(cv_und[i].x, cv_und[i].y);
      // Relative to the distance from the principal point (ideal pixels reach thousands of px at 80°).
      const double scale = std::max(1.0, (theirs - Vec2d(cam.cx(), cam.cy())).norm());
      max_rel = std::max(max_rel, (ours[i] - theirs).norm() / scale);
    }
    CHECK(max_rel < 1e-9);
  }
}

// ---- resizing and the variant ---------------------------------------------------------------------------
TEMPLATE_TEST_CASE("scaled cameras project to scaled pixels", "[geometry][camera]", PinholeRadtan, KannalaBrandt) {
  std::mt19937 rng(23);
  for (const TestType& cam : example_cameras<TestType>()) {
    const TestType half = cam.scaled(0.5, 0.75);
    CHECK(half.width() == static_cast<int>(std::lround(cam.width() * 0.5)));
    CHECK(half.height() == static_cast<int>(std::lround(cam.height() * 0.75)));
    for (const Vec3d& p : random_points_in_view(cam, 20, rng)) {
      const Vec2d a = cam.template project<double>(p), b = half.template project<double>(p);
      CHECK(std::abs(b.x() - 0.5 * a.x()) < 1e-9);
      CHECK(std::abs(b.y() - 0.75 * a.y()) < 1e-9);
    }
  }
  // ORB-SLAM3 EuRoC.yaml: 752×480 resized to 600×350.
  const PinholeRadtan euroc = example_cameras<PinholeRadtan>()[1];
  const PinholeRadtan small = euroc.resized(600, 350);
  CHECK(small.width() == 600);
  CHECK(small.height() == 350);
  CHECK(small.fx() == Approx(458.654 * 600.0 / 752.0));
  CHECK(small.cy() == Approx(248.375 * 350.0 / 480.0));
  CHECK(small.k1() == euroc.k1());
}

TEST_CASE("AnyCamera forwards to the model it holds", "[geometry][camera]") {
  const PinholeRadtan pin = example_cameras<PinholeRadtan>()[2];
  const KannalaBrandt kb = example_cameras<KannalaBrandt>()[1];
  const std::vector<AnyCamera> cams{pin, kb};
  CHECK(cams[0].holds<PinholeRadtan>());
  CHECK(cams[1].holds<KannalaBrandt>());
  CHECK(cams[0].get_if<KannalaBrandt>() == nullptr);
  CHECK(cams[0].name() == "PinHole");
  CHECK(cams[1].name() == "KannalaBrandt8");
  CHECK(cams[0].num_params() == 9);
  CHECK(cams[1].num_params() == 8);
  CHECK((cams[1].params() - Eigen::VectorXd(kb.params())).norm() == 0.0);
  CHECK((cams[0].K() - pin.K()).norm() == 0.0);
  CHECK(cams[1].width() == kb.width());
  CHECK(cams[1].height() == kb.height());

  const Vec3d p(0.3, -0.2, 1.7);
  CHECK((cams[0].project<double>(p) - pin.project<double>(p)).norm() == 0.0);
  CHECK((cams[1].project<double>(p) - kb.project<double>(p)).norm() == 0.0);
  Mat<double, 2, 3> J_any, J_kb;
  Mat<double, 2, 8> Jp_kb;
  Eigen::MatrixXd Jp_any;
  cams[1].project(p, J_any, &Jp_any);
  kb.project(p, J_kb, &Jp_kb);
  CHECK((J_any - J_kb).norm() == 0.0);
  REQUIRE(Jp_any.rows() == 2);
  REQUIRE(Jp_any.cols() == 8);
  CHECK((Jp_any - Jp_kb).norm() == 0.0);
  CHECK((*cams[1].unproject(Vec2d(10.0, 20.0)) - *kb.unproject(Vec2d(10.0, 20.0))).norm() == 0.0);
  CHECK((cams[0].undistort_points({Vec2d(5.0, 7.0)})[0] - pin.undistort_points({Vec2d(5.0, 7.0)})[0]).norm() == 0.0);
  CHECK(cams[0].project_checked(Vec3d(0, 0, -1)) == std::nullopt);
  CHECK(cams[1].scaled(0.5, 0.5).get_if<KannalaBrandt>()->fx() == Approx(0.5 * kb.fx()));
  CHECK(cams[0].resized(320, 240).width() == 320);
  // visit gives monomorphic access to the concrete model.
  const int n = cams[1].visit([](const auto& c) { return std::decay_t<decltype(c)>::kNumParams; });
  CHECK(n == 8);
}

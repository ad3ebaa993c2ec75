// SPDX-License-Identifier: BSD-3-Clause
// flowslam/geometry: two-view triangulation (linear DLT, midpoint) and the ray parallax test.
//
// Rays are given in their own camera frame, either as bearings (any positive scale; unit bearings from
// CameraModel::unproject work, including fisheye rays with z ≤ 0) or as normalized points (x, y) on
// the z = 1 plane. Poses are T_cam_world (world → camera), ORB-SLAM3's Tcw.
#pragma once

#include <cmath>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Largest cosine of the ray parallax for a new map point in local mapping (θ > 1.15°);
/// ORB-SLAM3 LocalMapping::CreateNewMapPoints (`cosParallaxRays < 0.9998`, monocular, non-inertial).
inline constexpr double kMaxCosParallaxMapping = 0.9998;
/// Parallax cosine below which a point of the initial two-view reconstruction must lie in front of both
/// cameras and counts as triangulated (θ > 0.36°); ORB-SLAM3 TwoViewReconstruction::CheckRT (0.99998).
inline constexpr double kMaxCosParallaxInitialization = 0.99998;

/// Cosine of the angle between the two viewing rays, both rotated into the world frame (ORB-SLAM3
/// CreateNewMapPoints computes it this way, before triangulating).
inline double ray_cos_parallax(const SE3d& T_cam1_world, const SE3d& T_cam2_world, const Vec3d& ray1_cam1,
                               const Vec3d& ray2_cam2) {
  const Vec3d r1 = T_cam1_world.so3().inverse() * ray1_cam1;
  const Vec3d r2 = T_cam2_world.so3().inverse() * ray2_cam2;
  return r1.dot(r2) / (r1.norm() * r2.norm());
}

/// Cosine of the angle at p_world between the directions to the two camera centres (ORB-SLAM3
/// TwoViewReconstruction::CheckRT computes it this way, from the triangulated point).
inline double point_cos_parallax(const SE3d& T_cam1_world, const SE3d& T_cam2_world, const Vec3d& p_world) {
  const Vec3d n1 = p_world - T_cam1_world.inverse().translation();
  const Vec3d n2 = p_world - T_cam2_world.inverse().translation();
  return n1.dot(n2) / (n1.norm() * n2.norm());
}

namespace detail {

/// Homogeneous DLT solution X (unit norm) of x_i ∝ P_i X for two views (Hartley & Zisserman §12.2).
/// Each ray contributes the two rows uᵀP, vᵀP with (u, v) an orthonormal basis of the plane orthogonal
/// to the ray; for z = 1 rays this spans the same constraints as ORB-SLAM3's (x P₃ − P₁, y P₃ − P₂)
/// (GeometricTools::Triangulate) while also accepting rays with z ≤ 0. Solved by SVD of the 4×4 system.
inline Vec4d triangulate_dlt_homogeneous(const Mat<double, 3, 4>& P1, const Mat<double, 3, 4>& P2, const Vec3d& ray1,
                                         const Vec3d& ray2) {
  Mat4d A;
  const Vec3d b1 = ray1.normalized(), b2 = ray2.normalized();
  const Vec3d u1 = b1.unitOrthogonal(), u2 = b2.unitOrthogonal();
  A.row(0) = u1.transpose() * P1;
  A.row(1) = b1.cross(u1).transpose() * P1;
  A.row(2) = u2.transpose() * P2;
  A.row(3) = b2.cross(u2).transpose() * P2;
  const Eigen::JacobiSVD<Mat4d> svd(A, Eigen::ComputeFullV);
  return svd.matrixV().col(3);
}

/// Euclidean point of a homogeneous one, or nullopt at (or numerically near) infinity.
inline std::optional<Vec3d> dehomogenize(const Vec4d& X) {
  if (!X.allFinite() || !(std::abs(X[3]) > 1e-12 * X.head<3>().norm())) return std::nullopt;
  return Vec3d(X.head<3>() / X[3]);
}

/// True when p_cam lies on the forward half of the ray (p_cam · ray > 0): z > 0 for z = 1 rays.
inline bool in_front(const Vec3d& p_cam, const Vec3d& ray) { return p_cam.dot(ray) > 0.0; }

}  // namespace detail

/// Linear (DLT) triangulation of the world point seen along ray1 from camera 1 and ray2 from camera 2.
/// Returns nullopt when the solution is at infinity (parallel rays), non-finite, or behind either
/// camera (p_cam · ray ≤ 0). The parallax test is left to the caller (ray_cos_parallax, constants above).
inline std::optional<Vec3d> triangulate_dlt(const SE3d& T_cam1_world, const SE3d& T_cam2_world, const Vec3d& ray1_cam1,
                                            const Vec3d& ray2_cam2) {
  const auto p_world = detail::dehomogenize(detail::triangulate_dlt_homogeneous(
      T_cam1_world.matrix3x4(), T_cam2_world.matrix3x4(), ray1_cam1, ray2_cam2));
  if (!p_world || !detail::in_front(T_cam1_world * *p_world, ray1_cam1) ||
      !detail::in_front(T_cam2_world * *p_world, ray2_cam2))
    return std::nullopt;
  return p_world;
}

/// triangulate_dlt for normalized points (x, y, 1).
inline std::optional<Vec3d> triangulate_dlt(const SE3d& T_cam1_world, const SE3d& T_cam2_world, const Vec2d& xn1,
                                            const Vec2d& xn2) {
  return triangulate_dlt(T_cam1_world, T_cam2_world, Vec3d(xn1.x(), xn1.y(), 1.0), Vec3d(xn2.x(), xn2.y(), 1.0));
}

/// Midpoint triangulation: the point halfway between the closest points of the two rays (Hartley &
/// Sturm 1997 §5.3). Returns nullopt when the rays are parallel (sin² of their angle < 1e-12) or when
/// either closest point lies behind its camera.
inline std::optional<Vec3d> triangulate_midpoint(const SE3d& T_cam1_world, const SE3d& T_cam2_world,
                                                 const Vec3d& ray1_cam1, const Vec3d& ray2_cam2) {
  const SE3d T_world_cam1 = T_cam1_world.inverse(), T_world_cam2 = T_cam2_world.inverse();
  const Vec3d c1 = T_world_cam1.translation(), c2 = T_world_cam2.translation();
  const Vec3d d1 = T_world_cam1.so3() * ray1_cam1.normalized();
  const Vec3d d2 = T_world_cam2.so3() * ray2_cam2.normalized();
  // Minimise |c1 + s1 d1 − c2 − s2 d2|² over (s1, s2), with |d1| = |d2| = 1.
  const double b = d1.dot(d2);
  const double det = 1.0 - b * b;
  if (!(det > 1e-12)) return std::nullopt;
  const Vec3d c21 = c2 - c1;
  const double e1 = d1.dot(c21), e2 = d2.dot(c21);
  const double s1 = (e1 - b * e2) / det;
  const double s2 = (b * e1 - e2) / det;
  if (!(s1 > 0.0) || !(s2 > 0.0)) return std::nullopt;
  return Vec3d(0.5 * ((c1 + s1 * d1) + (c2 + s2 * d2)));
}

/// triangulate_midpoint for normalized points (x, y, 1).
inline std::optional<Vec3d> triangulate_midpoint(const SE3d& T_cam1_world, const SE3d& T_cam2_world,
                                                 const Vec2d& xn1, const Vec2d& xn2) {
  return triangulate_midpoint(T_cam1_world, T_cam2_world, Vec3d(xn1.x(), xn1.y(), 1.0),
                              Vec3d(xn2.x(), xn2.y(), 1.0));
}

FLOWSLAM_END_NAMESPACE

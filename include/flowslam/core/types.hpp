// SPDX-License-Identifier: BSD-3-Clause
// flowslam/core: Eigen aliases and small index types shared by every module.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

template <typename S> using Vec2 = Eigen::Matrix<S, 2, 1>;
template <typename S> using Vec3 = Eigen::Matrix<S, 3, 1>;
template <typename S> using Vec4 = Eigen::Matrix<S, 4, 1>;
template <typename S> using Vec6 = Eigen::Matrix<S, 6, 1>;
template <typename S> using Vec7 = Eigen::Matrix<S, 7, 1>;
template <typename S> using Mat2 = Eigen::Matrix<S, 2, 2>;
template <typename S> using Mat3 = Eigen::Matrix<S, 3, 3>;
template <typename S> using Mat4 = Eigen::Matrix<S, 4, 4>;
template <typename S> using Mat6 = Eigen::Matrix<S, 6, 6>;
template <typename S> using Mat7 = Eigen::Matrix<S, 7, 7>;
template <typename S, int R, int C> using Mat = Eigen::Matrix<S, R, C>;

using Vec2d = Vec2<double>;
using Vec3d = Vec3<double>;
using Vec4d = Vec4<double>;
using Vec6d = Vec6<double>;
using Mat2d = Mat2<double>;
using Mat3d = Mat3<double>;
using Mat4d = Mat4<double>;
using Mat6d = Mat6<double>;
using Vec2f = Vec2<float>;
using Vec3f = Vec3<float>;

/// Time stamps are kept as integer nanoseconds so that exact ties (e.g. EuRoC V102, 5 ms apart)
/// break deterministically; see docs/evaluation.md.
using TimestampNs = std::int64_t;

using FrameId = std::int64_t;
using KeyFrameId = std::int64_t;
using MapPointId = std::int64_t;

FLOWSLAM_END_NAMESPACE

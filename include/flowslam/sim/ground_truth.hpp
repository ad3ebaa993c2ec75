// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: exact optical-flow ground truth between two rendered frames, with a validity mask
// for occlusions, out-of-view pixels and moving bodies.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <opencv2/core.hpp>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/sim/renderer.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// Dense flow from frame i to frame j: flow (CV_32FC2, (du, dv), 0 at invalid pixels, never NaN) and
/// mask (CV_8U, 1 = valid). Convention (OpenCV/KITTI forward flow): I_i(u, v) ≈ I_j(u + du, v + dv).
struct FlowGt {
  cv::Mat flow;
  cv::Mat mask;
};

struct FlowGtOptions {
  /// A pixel is occluded in j when |z_j − D_j(u', v')| / D_j(u', v') ≥ this for both the nearest and the
  /// bilinear sample of j's depth (the test of ../shared/data/.../flow_gt/README.md).
  double occlusion_rel_tol = 0.05;
};

/// Flow by back-projecting pixel (u, v) of frame i with its z-depth, moving it into camera j
/// (X_j = T_cj_w · T_w_ci · X_i) and projecting. Invalid: no depth, a moving body in i or at the target
/// in j, behind camera j, outside j's image [0, W−1]×[0, H−1], or occluded in j.
[[nodiscard]] inline FlowGt compute_flow(const CameraIntrinsics& K, const cv::Mat& depth_i, const cv::Mat& object_i,
                                         const SE3d& T_world_cam_i, const SE3d& T_world_cam_j, const cv::Mat& depth_j,
                                         const cv::Mat& object_j, const FlowGtOptions& opt = {}) {
  FLOWSLAM_ASSERT(depth_i.type() == CV_32F && depth_j.type() == CV_32F, "depth must be CV_32F");
  FlowGt gt{cv::Mat(depth_i.size(), CV_32FC2), cv::Mat(depth_i.size(), CV_8U)};
  const SE3d T_j_i = T_world_cam_j.inverse() * T_world_cam_i;
  const Mat3d R = T_j_i.rotation_matrix();
  const Vec3d t = T_j_i.translation();
  const int W = depth_i.cols, H = depth_i.rows;
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      const float* d = depth_i.ptr<float>(v);
      const std::uint8_t* oi = object_i.ptr<std::uint8_t>(v);
      auto* f = gt.flow.ptr<cv::Vec2f>(v);
      std::uint8_t* m = gt.mask.ptr<std::uint8_t>(v);
      for (int u = 0; u < W; ++u) {
        f[u] = cv::Vec2f(0.0f, 0.0f);
        m[u] = 0;
        if (!(d[u] > 0.0f) || oi[u] != 0) continue;
        const Vec3d Xj = R * K.unproject(u, v, d[u]) + t;
        if (Xj.z() <= 1e-6) continue;
        const double uj = K.fx * Xj.x() / Xj.z() + K.cx, vj = K.fy * Xj.y() / Xj.z() + K.cy;
        if (!(uj >= 0.0 && uj <= W - 1 && vj >= 0.0 && vj <= H - 1)) continue;
        const int un = static_cast<int>(std::lround(uj)), vn = static_cast<int>(std::lround(vj));
        if (object_j.at<std::uint8_t>(vn, un) != 0) continue;
        const double dn = depth_j.at<float>(vn, un);
        bool visible = dn > 0 && std::abs(Xj.z() - dn) < opt.occlusion_rel_tol * dn;
        if (!visible) {
          const int u0 = std::min(static_cast<int>(uj), W - 2), v0 = std::min(static_cast<int>(vj), H - 2);
          const double au = uj - u0, av = vj - v0;
          const double db = (1 - av) * ((1 - au) * depth_j.at<float>(v0, u0) + au * depth_j.at<float>(v0, u0 + 1)) +
                            av * ((1 - au) * depth_j.at<float>(v0 + 1, u0) + au * depth_j.at<float>(v0 + 1, u0 + 1));
          visible = db > 0 && std::abs(Xj.z() - db) < opt.occlusion_rel_tol * db;
        }
        if (!visible) continue;
        f[u] = cv::Vec2f(static_cast<float>(uj - u), static_cast<float>(vj - v));
        m[u] = 1;
      }
    }
  });
  return gt;
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE

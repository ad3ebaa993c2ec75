// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: per-pixel ray caster for quad scenes — exact perspective, z-depth, visibility,
// trilinear mip-mapped texturing and baked lighting; tiled, culled and multi-threaded.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/sim/scene.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// Pinhole intrinsics of the simulated camera. Pixel (u, v) with integer coordinates is a pixel centre
/// (the TartanAir ground-truth convention: cx = 320 for a 640-pixel-wide image, no +0.5 shift).
struct CameraIntrinsics {
  int width = 640;
  int height = 480;
  double fx = 320.0;
  double fy = 320.0;
  double cx = 320.0;
  double cy = 240.0;

  [[nodiscard]] Vec3d unproject(double u, double v, double z) const {
    return Vec3d((u - cx) / fx * z, (v - cy) / fy * z, z);
  }
  [[nodiscard]] Vec2d project(const Vec3d& p_cam) const {
    return Vec2d(fx * p_cam.x() / p_cam.z() + cx, fy * p_cam.y() / p_cam.z() + cy);
  }
  friend bool operator==(const CameraIntrinsics&, const CameraIntrinsics&) = default;
};

/// Object id of pixels that hit nothing.
inline constexpr std::uint8_t kNoObject = 255;

/// What one render produces: radiance (CV_32F, linear, ≈ [0, 1.5]), z-depth in metres (CV_32F, 0 where
/// nothing was hit) and the id of the surface's body (CV_8U: 0 static scene, k ≥ 1 dynamic body k−1,
/// kNoObject for no hit).
struct RenderOutput {
  cv::Mat radiance;
  cv::Mat depth;
  cv::Mat object;
};

/// Ray caster. Every pixel is independent, so the output is bit-identical for any thread count.
/// Not safe to call concurrently on one instance (it keeps per-frame scratch space).
class Renderer {
 public:
  /// Tiles of kTile×kTile pixels share a culled, depth-sorted candidate list.
  static constexpr int kTile = 16;
  /// Near clipping distance (m).
  static constexpr double kNear = 0.02;
  /// Mip-level bias (levels): a mild low-pass standing in for the optics' blur. Box mip chains pass
  /// some content near the pixel Nyquist frequency; without a bias, dense high-contrast textures
  /// (foliage) seen at 5–10 m alias enough to break brightness constancy under bilinear warping
  /// (measured GT warp MAE on easy_03, frames 20/61/100/150: 2.6–3.4 gray levels without, 1.4–1.8 with it).
  static constexpr float kLodBias = 0.75f;

  Renderer(const Scene& scene, const CameraIntrinsics& K) : scene_(&scene), K_(K) {
    ntx_ = (K_.width + kTile - 1) / kTile;
    nty_ = (K_.height + kTile - 1) / kTile;
    tiles_.resize(static_cast<std::size_t>(ntx_) * nty_);
  }

  [[nodiscard]] const CameraIntrinsics& intrinsics() const noexcept { return K_; }

  /// Renders the scene seen by a camera at T_scene_cam (optical axes: x right, y down, z forward) at
  /// time `time` (s) for the moving bodies, under lighting state `light_state` (0 or 1). With
  /// `shade == false` only depth and object ids are computed (radiance is left untouched).
  void render(const SE3d& T_scene_cam, double time, int light_state, RenderOutput& out, bool shade = true) {
    out.depth.create(K_.height, K_.width, CV_32F);
    out.object.create(K_.height, K_.width, CV_8U);
    if (shade) out.radiance.create(K_.height, K_.width, CV_32F);
    prepare(T_scene_cam, time, std::clamp(light_state, 0, 1));
    cv::parallel_for_(cv::Range(0, nty_), [&](const cv::Range& range) {
      for (int ty = range.start; ty < range.end; ++ty) render_tile_row(ty, out, shade);
    });
  }

 private:
  struct Prepared {
    float an, bn, cn;  // n·d(u,v) = an u + bn v + cn, d = R (K⁻¹ [u v 1]) (z-component of d_cam is 1)
    float au, bu, cu;  // axis_u·d
    float av, bv, cv;  // axis_v·d
    float nc;          // n·(o − c)
    float su, sv;      // (c − o)·axis_u, (c − o)·axis_v
    float size_u, size_v;
    float zmin;        // lower bound of the z-depth over the (near-clipped) quad
    const MipTexture* tex;
    float inv_texel, off_u, off_v, gain, bias;
    const float* lm;  // lightmap nodes or nullptr
    int lm_nu, lm_nv;
    float inv_cell_u, inv_cell_v;
    float flat_light;
    std::uint8_t object;
  };

  void add_candidate(const Quad& q, const Vec3d& n_in, std::uint8_t object, float flat_light, int light_state,
                     const Mat3d& R_wc, const Vec3d& c) {
    Vec3d n = n_in;
    const double side = n.dot(c - q.origin);
    if (side <= 0.0) {
      if (!q.two_sided) return;  // back face
      n = -n;
    }
    // Corners in camera coordinates, clipped against z >= kNear (Sutherland–Hodgman, one plane).
    std::array<Vec3d, 4> p;
    for (int i = 0; i < 4; ++i) p[static_cast<std::size_t>(i)] = R_wc.transpose() * (q.corner(i) - c);
    std::array<Vec3d, 8> clipped;
    int m = 0;
    for (int i = 0; i < 4; ++i) {
      const Vec3d& a = p[static_cast<std::size_t>(i)];
      const Vec3d& b = p[static_cast<std::size_t>((i + 1) % 4)];
      const bool ina = a.z() >= kNear, inb = b.z() >= kNear;
      if (ina) clipped[static_cast<std::size_t>(m++)] = a;
      if (ina != inb) clipped[static_cast<std::size_t>(m++)] = a + (b - a) * ((kNear - a.z()) / (b.z() - a.z()));
    }
    if (m < 3) return;
    double umin = 1e30, umax = -1e30, vmin = 1e30, vmax = -1e30, zmin = 1e30;
    for (int i = 0; i < m; ++i) {
      const Vec3d& x = clipped[static_cast<std::size_t>(i)];
      const double u = K_.fx * x.x() / x.z() + K_.cx, v = K_.fy * x.y() / x.z() + K_.cy;
      umin = std::min(umin, u);
      umax = std::max(umax, u);
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
      zmin = std::min(zmin, x.z());
    }
    const int u0 = std::max(0, static_cast<int>(std::floor(std::max(-1.0, umin))) - 1);
    const int u1 = std::min(K_.width - 1, static_cast<int>(std::ceil(std::min(1e6, umax))) + 1);
    const int v0 = std::max(0, static_cast<int>(std::floor(std::max(-1.0, vmin))) - 1);
    const int v1 = std::min(K_.height - 1, static_cast<int>(std::ceil(std::min(1e6, vmax))) + 1);
    if (u0 > u1 || v0 > v1) return;

    Prepared pr{};
    auto form = [&](const Vec3d& w, float& a, float& b, float& cc) {
      const Vec3d wc = R_wc.transpose() * w;
      a = static_cast<float>(wc.x() / K_.fx);
      b = static_cast<float>(wc.y() / K_.fy);
      cc = static_cast<float>(wc.z() - wc.x() * K_.cx / K_.fx - wc.y() * K_.cy / K_.fy);
    };
    form(n, pr.an, pr.bn, pr.cn);
    form(q.axis_u, pr.au, pr.bu, pr.cu);
    form(q.axis_v, pr.av, pr.bv, pr.cv);
    pr.nc = static_cast<float>(n.dot(q.origin - c));
    pr.su = static_cast<float>((c - q.origin).dot(q.axis_u));
    pr.sv = static_cast<float>((c - q.origin).dot(q.axis_v));
    pr.size_u = static_cast<float>(q.size_u);
    pr.size_v = static_cast<float>(q.size_v);
    pr.zmin = static_cast<float>(zmin);
    const Material& mat = scene_->materials[static_cast<std::size_t>(q.material)];
    pr.tex = &scene_->textures[static_cast<std::size_t>(mat.texture)];
    pr.inv_texel = static_cast<float>(1.0 / mat.texel_m);
    pr.off_u = mat.offset_u;
    pr.off_v = mat.offset_v;
    pr.gain = mat.gain;
    pr.bias = mat.bias;
    pr.lm = nullptr;
    pr.flat_light = mat.emissive ? 1.0f : flat_light;
    if (q.lightmap >= 0 && !mat.emissive) {
      const LightMap& lm = scene_->lightmaps[static_cast<std::size_t>(q.lightmap)];
      pr.lm = lm.values[static_cast<std::size_t>(light_state)].data();
      pr.lm_nu = lm.nu;
      pr.lm_nv = lm.nv;
      pr.inv_cell_u = static_cast<float>(1.0 / lm.cell_u);
      pr.inv_cell_v = static_cast<float>(1.0 / lm.cell_v);
    }
    pr.object = object;
    const int idx = static_cast<int>(prepared_.size());
    prepared_.push_back(pr);
    for (int ty = v0 / kTile; ty <= v1 / kTile; ++ty)
      for (int tx = u0 / kTile; tx <= u1 / kTile; ++tx) tiles_[static_cast<std::size_t>(ty) * ntx_ + tx].push_back(idx);
  }

  void prepare(const SE3d& T_scene_cam, double time, int light_state) {
    prepared_.clear();
    for (auto& t : tiles_) t.clear();
    const Mat3d R_wc = T_scene_cam.rotation_matrix();
    const Vec3d c = T_scene_cam.translation();
    for (const Quad& q : scene_->quads) add_candidate(q, q.normal(), 0, 1.0f, light_state, R_wc, c);
    const Lighting& light = scene_->lighting[static_cast<std::size_t>(light_state)];
    for (std::size_t k = 0; k < scene_->dynamics.size(); ++k) {
      const DynamicBox& b = scene_->dynamics[k];
      const SE3d T = b.pose(time);
      const Mat3d R = T.rotation_matrix();
      const auto faces = box_faces(b.half_extent, b.materials);
      for (Quad q : faces) {
        q.origin = T * q.origin;
        q.axis_u = R * q.axis_u;
        q.axis_v = R * q.axis_v;
        const Vec3d n = q.normal();
        const Vec3d centre = q.origin + 0.5 * (q.size_u * q.axis_u + q.size_v * q.axis_v);
        add_candidate(q, n, static_cast<std::uint8_t>(k + 1), static_cast<float>(light.at(centre, n)), light_state,
                      R_wc, c);
      }
    }
    for (auto& t : tiles_)
      std::sort(t.begin(), t.end(), [&](int a, int b) {
        const float za = prepared_[static_cast<std::size_t>(a)].zmin, zb = prepared_[static_cast<std::size_t>(b)].zmin;
        return za < zb || (za == zb && a < b);
      });
  }

  void render_tile_row(int ty, RenderOutput& out, bool shade) const {
    const int v_begin = ty * kTile, v_end = std::min(K_.height, v_begin + kTile);
    for (int tx = 0; tx < ntx_; ++tx) {
      const std::vector<int>& cand = tiles_[static_cast<std::size_t>(ty) * ntx_ + tx];
      const int u_begin = tx * kTile, u_end = std::min(K_.width, u_begin + kTile);
      for (int v = v_begin; v < v_end; ++v) {
        float* depth = out.depth.ptr<float>(v);
        std::uint8_t* obj = out.object.ptr<std::uint8_t>(v);
        float* rad = shade ? out.radiance.ptr<float>(v) : nullptr;
        const float fv = static_cast<float>(v);
        for (int u = u_begin; u < u_end; ++u) {
          const float fu = static_cast<float>(u);
          float best_t = std::numeric_limits<float>::infinity();
          const Prepared* best = nullptr;
          float best_s = 0.0f, best_r = 0.0f, best_nd = -1.0f;
          for (const int i : cand) {
            const Prepared& q = prepared_[static_cast<std::size_t>(i)];
            if (q.zmin >= best_t) break;
            const float nd = q.an * fu + q.bn * fv + q.cn;
            if (!(nd < -1e-9f)) continue;
            const float t = q.nc / nd;
            if (!(t < best_t) || t < static_cast<float>(kNear)) continue;
            const float s = q.su + t * (q.au * fu + q.bu * fv + q.cu);
            if (s < 0.0f || s > q.size_u) continue;
            const float r = q.sv + t * (q.av * fu + q.bv * fv + q.cv);
            if (r < 0.0f || r > q.size_v) continue;
            best_t = t;
            best = &q;
            best_s = s;
            best_r = r;
            best_nd = nd;
          }
          if (best == nullptr) {
            depth[u] = 0.0f;
            obj[u] = kNoObject;
            if (rad) rad[u] = 0.0f;
            continue;
          }
          depth[u] = best_t;
          obj[u] = best->object;
          if (rad) rad[u] = shade_pixel(*best, fu, fv, best_t, best_s, best_r, best_nd);
        }
      }
    }
  }

  [[nodiscard]] static float shade_pixel(const Prepared& q, float fu, float fv, float t, float s, float r, float nd) {
    // Texture footprint: derivatives of the hit's surface coordinates per pixel step (ray differentials
    // on a plane: ∂s/∂u = t (a_u − (u·d) a_n / (n·d)), same for r and for the v direction).
    const float k = 1.0f / nd;
    const float ud = q.au * fu + q.bu * fv + q.cu;
    const float vd = q.av * fu + q.bv * fv + q.cv;
    const float dsx = t * (q.au - ud * q.an * k), drx = t * (q.av - vd * q.an * k);
    const float dsy = t * (q.bu - ud * q.bn * k), dry = t * (q.bv - vd * q.bn * k);
    const float foot2 = std::max(dsx * dsx + drx * drx, dsy * dsy + dry * dry) * q.inv_texel * q.inv_texel;
    const float lod = 0.5f * fast_log2(std::max(foot2, 1e-12f)) + kLodBias;
    const float albedo = q.gain * q.tex->sample(s * q.inv_texel + q.off_u, r * q.inv_texel + q.off_v, lod) + q.bias;
    float light = q.flat_light;
    if (q.lm != nullptr) {
      const float x = std::clamp(s * q.inv_cell_u, 0.0f, static_cast<float>(q.lm_nu));
      const float y = std::clamp(r * q.inv_cell_v, 0.0f, static_cast<float>(q.lm_nv));
      const int x0 = std::min(static_cast<int>(x), q.lm_nu - 1), y0 = std::min(static_cast<int>(y), q.lm_nv - 1);
      const float ax = x - static_cast<float>(x0), ay = y - static_cast<float>(y0);
      const int stride = q.lm_nu + 1;
      const float* p0 = q.lm + static_cast<std::ptrdiff_t>(y0) * stride + x0;
      const float* p1 = p0 + stride;
      const float a = p0[0] + ax * (p0[1] - p0[0]);
      const float b = p1[0] + ax * (p1[1] - p1[0]);
      light = a + ay * (b - a);
    }
    return albedo * light;
  }

  const Scene* scene_;
  CameraIntrinsics K_;
  int ntx_ = 0, nty_ = 0;
  std::vector<Prepared> prepared_;
  std::vector<std::vector<int>> tiles_;
};

}  // namespace sim
FLOWSLAM_END_NAMESPACE

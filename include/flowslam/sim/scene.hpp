// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: scene description — textured quads (planes, boxes, rooms), baked world-fixed lighting,
// and independently moving textured boxes.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "flowslam/core/types.hpp"
#include "flowslam/geometry/se3.hpp"
#include "flowslam/sim/texture.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// How a surface looks: albedo = gain · texture(s/texel + offset) + bias.
struct Material {
  int texture = 0;         ///< index into Scene::textures
  double texel_m = 0.005;  ///< metres per level-0 texel
  float gain = 1.0f;
  float bias = 0.0f;
  float offset_u = 0.0f;   ///< texture offset in texels (so one texture looks different on two surfaces)
  float offset_v = 0.0f;
  bool emissive = false;   ///< ignores lighting (sky)
};

/// A rectangle origin + a·axis_u + b·axis_v, a ∈ [0, size_u], b ∈ [0, size_v]. Its front side faces
/// normal = axis_u × axis_v; one-sided quads are invisible from behind, two-sided ones are seen from both.
struct Quad {
  Vec3d origin = Vec3d::Zero();
  Vec3d axis_u = Vec3d::UnitX();  ///< unit
  Vec3d axis_v = Vec3d::UnitY();  ///< unit, orthogonal to axis_u
  double size_u = 1.0;
  double size_v = 1.0;
  int material = 0;
  bool two_sided = false;
  int lightmap = -1;  ///< index into Scene::lightmaps; -1 = flat light (dynamic bodies, emissive)

  [[nodiscard]] Vec3d normal() const { return axis_u.cross(axis_v); }
  [[nodiscard]] Vec3d corner(int i) const {
    const double a = (i == 1 || i == 2) ? size_u : 0.0;
    const double b = (i >= 2) ? size_v : 0.0;
    return origin + a * axis_u + b * axis_v;
  }
};

/// Quad from an origin and two edge vectors (orthogonal); the front side faces edge_u × edge_v.
[[nodiscard]] inline Quad make_quad(const Vec3d& origin, const Vec3d& edge_u, const Vec3d& edge_v, int material,
                                    bool two_sided = false) {
  Quad q;
  q.origin = origin;
  q.size_u = edge_u.norm();
  q.size_v = edge_v.norm();
  q.axis_u = edge_u / q.size_u;
  q.axis_v = edge_v / q.size_v;
  q.material = material;
  q.two_sided = two_sided;
  return q;
}

/// Point light with a smooth falloff I / (1 + d²/r²) and Lambert cosine.
struct PointLight {
  Vec3d position = Vec3d::Zero();
  double intensity = 1.0;
  double radius = 3.0;
};

/// World-fixed illumination (so the brightness-constancy assumption of optical flow holds exactly).
struct Lighting {
  double ambient = 0.4;
  Vec3d sun_direction = Vec3d(0.3, 0.2, 1.0).normalized();  ///< towards the sun
  double sun = 0.0;
  std::vector<PointLight> points;

  /// Irradiance factor at point p with unit normal n.
  [[nodiscard]] double at(const Vec3d& p, const Vec3d& n) const {
    double l = ambient + sun * std::max(0.0, n.dot(sun_direction));
    for (const auto& pl : points) {
      const Vec3d d = pl.position - p;
      const double d2 = d.squaredNorm();
      const double c = n.dot(d) / std::sqrt(std::max(1e-12, d2));
      if (c > 0) l += pl.intensity * c / (1.0 + d2 / (pl.radius * pl.radius));
    }
    return l;
  }
};

/// Lighting of one static quad baked on a regular grid of nodes (bilinear between them), for each of
/// the two lighting states (before / after an illumination change).
struct LightMap {
  int nu = 1, nv = 1;          ///< cells per side; nodes are (nu+1)×(nv+1)
  double cell_u = 1.0, cell_v = 1.0;
  std::array<std::vector<float>, 2> values;
};

/// A textured box that moves on its own: centre(t) = center0 + amplitude·sin(ω t + φ), yaw(t) = yaw0 +
/// yaw_rate·t about the scene's vertical (z) axis.
struct DynamicBox {
  Vec3d half_extent = Vec3d(0.3, 0.3, 0.3);
  std::array<int, 6> materials = {0, 0, 0, 0, 0, 0};  ///< +x, −x, +y, −y, +z, −z faces
  Vec3d center0 = Vec3d::Zero();
  Vec3d amplitude = Vec3d::Zero();
  double omega = 1.0;
  double phase = 0.0;
  double yaw0 = 0.0;
  double yaw_rate = 0.0;

  /// T_world_box at time t (seconds).
  [[nodiscard]] SE3d pose(double t) const {
    const double yaw = yaw0 + yaw_rate * t;
    const Mat3d R = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
    return SE3d(R, Vec3d(center0 + amplitude * std::sin(omega * t + phase)));
  }
};

/// The six outward faces of an axis-aligned box of half extents h centred at the origin (front = out).
[[nodiscard]] inline std::array<Quad, 6> box_faces(const Vec3d& h, const std::array<int, 6>& materials) {
  std::array<Quad, 6> f;
  const Vec3d X = Vec3d::UnitX(), Y = Vec3d::UnitY(), Z = Vec3d::UnitZ();
  // (normal, a, b) with a × b = normal.
  const std::array<std::array<Vec3d, 3>, 6> frames = {{{X, Y, Z}, {-X, Z, Y}, {Y, Z, X}, {-Y, X, Z}, {Z, X, Y}, {-Z, Y, X}}};
  for (int i = 0; i < 6; ++i) {
    const Vec3d& n = frames[i][0];
    const Vec3d& a = frames[i][1];
    const Vec3d& b = frames[i][2];
    const double hn = std::abs(n.dot(h)), ha = std::abs(a.dot(h)), hb = std::abs(b.dot(h));
    f[static_cast<std::size_t>(i)] =
        make_quad(hn * n - ha * a - hb * b, 2 * ha * a, 2 * hb * b, materials[static_cast<std::size_t>(i)]);
  }
  return f;
}

/// A complete static scene plus its moving bodies. Scene frame: z up, metres.
struct Scene {
  std::vector<MipTexture> textures;
  std::vector<Material> materials;
  std::vector<Quad> quads;  ///< static geometry
  std::vector<LightMap> lightmaps;
  std::vector<DynamicBox> dynamics;
  std::array<Lighting, 2> lighting;  ///< [0] normal, [1] after an abrupt illumination change

  int add_texture(const cv::Mat& albedo) {
    textures.emplace_back(albedo);
    return static_cast<int>(textures.size()) - 1;
  }
  int add_material(const Material& m) {
    materials.push_back(m);
    return static_cast<int>(materials.size()) - 1;
  }
  void add_quad(const Quad& q) { quads.push_back(q); }

  /// A static box with the given yaw about z, centred at `center`; the bottom face is omitted when
  /// `on_floor` (never visible).
  void add_box(const Vec3d& center, const Vec3d& half, double yaw, const std::array<int, 6>& materials_pxnxpynypznz,
               bool on_floor = true) {
    const Mat3d R = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
    const auto faces = box_faces(half, materials_pxnxpynypznz);
    for (int i = 0; i < 6; ++i) {
      if (on_floor && i == 5) continue;
      Quad q = faces[static_cast<std::size_t>(i)];
      q.origin = center + R * q.origin;
      q.axis_u = R * q.axis_u;
      q.axis_v = R * q.axis_v;
      quads.push_back(q);
    }
  }
  void add_box(const Vec3d& center, const Vec3d& half, double yaw, int material, bool on_floor = true) {
    add_box(center, half, yaw, {material, material, material, material, material, material}, on_floor);
  }

  /// The inside of an axis-aligned room [lo, hi]: floor, ceiling (if `ceiling`), 4 walls facing inward.
  /// Walls are cut into panels of about `panel_m` along their length, each with a material drawn by
  /// `wall_material(index)`.
  template <typename WallMaterial>
  void add_room(const Vec3d& lo, const Vec3d& hi, int floor_material, int ceiling_material, bool ceiling,
                double panel_m, WallMaterial&& wall_material) {
    const Vec3d d = hi - lo;
    add_quad(make_quad(lo, Vec3d(d.x(), 0, 0), Vec3d(0, d.y(), 0), floor_material));  // faces +z
    if (ceiling) add_quad(make_quad(Vec3d(lo.x(), lo.y(), hi.z()), Vec3d(0, d.y(), 0), Vec3d(d.x(), 0, 0), ceiling_material));
    int k = 0;
    // Each wall: start corner, direction along the wall (seen from inside, left to right), length.
    // Traversed clockwise seen from above, so that dir × z points into the room.
    const std::array<std::pair<Vec3d, Vec3d>, 4> walls = {{{Vec3d(hi.x(), lo.y(), lo.z()), Vec3d(-1, 0, 0)},
                                                          {Vec3d(lo.x(), lo.y(), lo.z()), Vec3d(0, 1, 0)},
                                                          {Vec3d(lo.x(), hi.y(), lo.z()), Vec3d(1, 0, 0)},
                                                          {Vec3d(hi.x(), hi.y(), lo.z()), Vec3d(0, -1, 0)}}};
    for (const auto& [start, dir] : walls) {
      const double len = std::abs(dir.dot(d));
      const int n = std::max(1, static_cast<int>(std::round(len / panel_m)));
      for (int i = 0; i < n; ++i) {
        const Vec3d o = start + dir * (len * i / n);
        add_quad(make_quad(o, dir * (len / n), Vec3d(0, 0, d.z()), wall_material(k++)));
      }
    }
  }

  /// Bakes lightmaps for all static quads that do not have one yet (cells of about `cell_m`, at most
  /// 256 per side), for both lighting states. Emissive quads get none.
  void bake_lighting(double cell_m = 0.5) {
    for (auto& q : quads) {
      if (q.lightmap >= 0 || materials[static_cast<std::size_t>(q.material)].emissive) continue;
      LightMap lm;
      lm.nu = std::clamp(static_cast<int>(std::ceil(q.size_u / cell_m)), 1, 256);
      lm.nv = std::clamp(static_cast<int>(std::ceil(q.size_v / cell_m)), 1, 256);
      lm.cell_u = q.size_u / lm.nu;
      lm.cell_v = q.size_v / lm.nv;
      const Vec3d n = q.normal();
      for (int s = 0; s < 2; ++s) {
        auto& v = lm.values[static_cast<std::size_t>(s)];
        v.resize(static_cast<std::size_t>(lm.nu + 1) * (lm.nv + 1));
        for (int j = 0; j <= lm.nv; ++j)
          for (int i = 0; i <= lm.nu; ++i) {
            const Vec3d p = q.origin + (i * lm.cell_u) * q.axis_u + (j * lm.cell_v) * q.axis_v;
            double l = lighting[static_cast<std::size_t>(s)].at(p, n);
            if (q.two_sided) l = std::max(l, lighting[static_cast<std::size_t>(s)].at(p, -n));
            v[static_cast<std::size_t>(j) * (lm.nu + 1) + i] = static_cast<float>(l);
          }
      }
      lightmaps.push_back(std::move(lm));
      q.lightmap = static_cast<int>(lightmaps.size()) - 1;
    }
  }
};

}  // namespace sim
FLOWSLAM_END_NAMESPACE

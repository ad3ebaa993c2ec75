// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: procedural scene builders — hospital-like corridor rings, halls/hangars, outdoor
// parks/towns and dense forests, each built around the closed path the camera follows.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <string_view>
#include <vector>

#include "flowslam/sim/path.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/sim/scene.hpp"
#include "flowslam/sim/texture.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

enum class SceneKind { corridors, hall, outdoor, forest };

[[nodiscard]] inline std::string_view to_string(SceneKind k) {
  switch (k) {
    case SceneKind::corridors: return "corridors";
    case SceneKind::hall: return "hall";
    case SceneKind::outdoor: return "outdoor";
    case SceneKind::forest: return "forest";
  }
  return "?";
}

/// What a scene builder needs to know.
struct SceneParams {
  SceneKind kind = SceneKind::corridors;
  double path_length = 60.0;      ///< length of the closed centre-line (m)
  double clearance = 0.8;         ///< free radius around the centre-line kept clear of static objects (m)
  double camera_height = 1.4;     ///< nominal camera height (places floating bodies and lights)
  bool low_texture = false;       ///< nearly blank walls, floors and objects
  bool repetitive = false;        ///< repetitive motifs on the large surfaces
  int dynamic_objects = 0;        ///< independently moving boxes near the path
  double dynamic_s0 = 0.0;        ///< arc-length range where the moving boxes are put
  double dynamic_s1 = 30.0;
  double light_change_gain = 0.45;  ///< brightness of lighting state 1 relative to state 0
  int texture_size = 512;         ///< procedural texture resolution (power of two)
  double scale = 1.0;             ///< size multiplier for rooms / halls (hangar = 2)
  std::vector<cv::Mat> image_textures;  ///< optional user textures (CV_32F, square power of two)
};

/// A scene plus the centre-line it was built around.
struct BuiltScene {
  Scene scene;
  Path path;
  double ceiling_z = std::numeric_limits<double>::infinity();
};

namespace detail {

/// Texture / material palette shared by the builders.
class Palette {
 public:
  Palette(Scene& scene, const SceneParams& p, Rng& rng) : scene_(scene), p_(p), rng_(rng) {}

  /// A material of the given family; `large` marks walls/floors (low-texture and repetitive conditions
  /// act there), texel size in metres.
  int material(TextureKind kind, double texel_m, bool large, double gain_lo = 0.85, double gain_hi = 1.15) {
    TextureKind k = kind;
    if (p_.low_texture && kind != TextureKind::clouds) k = large || rng_.uniform() < 0.7 ? TextureKind::blank : TextureKind::concrete;
    if (p_.repetitive && large && kind != TextureKind::clouds)
      k = rng_.uniform() < 0.5 ? TextureKind::repetitive : (rng_.uniform() < 0.5 ? TextureKind::foliage : TextureKind::tiles);
    Material m;
    if (!p_.image_textures.empty() && !p_.low_texture && k != TextureKind::clouds && rng_.uniform() < 0.5) {
      const int i = rng_.uniform_int(0, static_cast<int>(p_.image_textures.size()) - 1);
      m.texture = image_texture(i);
    } else {
      m.texture = texture(k);
    }
    m.texel_m = texel_m * rng_.uniform(0.8, 1.25);
    m.gain = static_cast<float>(rng_.uniform(gain_lo, gain_hi));
    const auto sz = static_cast<float>(p_.texture_size);
    m.offset_u = static_cast<float>(rng_.uniform()) * sz;
    m.offset_v = static_cast<float>(rng_.uniform()) * sz;
    m.emissive = kind == TextureKind::clouds;
    return scene_.add_material(m);
  }

  TextureKind pick(std::initializer_list<TextureKind> kinds) {
    const int i = rng_.uniform_int(0, static_cast<int>(kinds.size()) - 1);
    return *(kinds.begin() + i);
  }

 private:
  int texture(TextureKind k) {
    const auto it = procedural_.find(k);
    if (it != procedural_.end()) return it->second;
    const int id = scene_.add_texture(make_texture(k, p_.texture_size, rng_.next()));
    procedural_[k] = id;
    return id;
  }
  int image_texture(int i) {
    const auto it = images_.find(i);
    if (it != images_.end()) return it->second;
    const int id = scene_.add_texture(p_.image_textures[static_cast<std::size_t>(i)]);
    images_[i] = id;
    return id;
  }

  Scene& scene_;
  const SceneParams& p_;
  Rng& rng_;
  std::map<TextureKind, int> procedural_;
  std::map<int, int> images_;
};

/// Vertical wall from a to b (2-D) between heights z0, z1, facing (b − a) × z, cut into panels.
inline void add_wall(Scene& scene, const Vec2d& a, const Vec2d& b, double z0, double z1, double panel_m,
                     const std::function<int()>& material) {
  const Vec2d d = b - a;
  const double len = d.norm();
  const int n = std::max(1, static_cast<int>(std::round(len / panel_m)));
  for (int i = 0; i < n; ++i) {
    const Vec2d o = a + d * (static_cast<double>(i) / n);
    scene.add_quad(make_quad(Vec3d(o.x(), o.y(), z0), Vec3d(d.x() / n, d.y() / n, 0), Vec3d(0, 0, z1 - z0), material()));
  }
}

/// Closed axis-aligned rectangle of walls; `inward` = seen from inside (a room), else from outside (a block).
inline void add_rect_walls(Scene& scene, const Vec2d& lo, const Vec2d& hi, double z0, double z1, bool inward,
                           double panel_m, const std::function<int()>& material) {
  const Vec2d c00 = lo, c10(hi.x(), lo.y()), c11 = hi, c01(lo.x(), hi.y());
  if (inward) {
    add_wall(scene, c10, c00, z0, z1, panel_m, material);
    add_wall(scene, c00, c01, z0, z1, panel_m, material);
    add_wall(scene, c01, c11, z0, z1, panel_m, material);
    add_wall(scene, c11, c10, z0, z1, panel_m, material);
  } else {
    add_wall(scene, c00, c10, z0, z1, panel_m, material);
    add_wall(scene, c10, c11, z0, z1, panel_m, material);
    add_wall(scene, c11, c01, z0, z1, panel_m, material);
    add_wall(scene, c01, c00, z0, z1, panel_m, material);
  }
}

/// Objects against a wall running from a to b whose front faces the corridor side `inward_n`.
inline void furnish_wall(Scene& scene, Palette& pal, Rng& rng, const Vec2d& a, const Vec2d& b, const Vec2d& inward_n,
                         double max_depth, double ceiling) {
  const Vec2d d = (b - a).normalized();
  const double len = (b - a).norm();
  const double yaw = std::atan2(d.y(), d.x());
  double x = rng.uniform(0.5, 2.0);
  while (x < len - 1.0) {
    const double kind = rng.uniform();
    double w = 0, dep = 0, h = 0;
    int mat = 0;
    if (kind < 0.3) {  // cabinet
      w = rng.uniform(0.5, 1.4), dep = rng.uniform(0.3, 0.6), h = rng.uniform(0.8, 2.0);
      mat = pal.material(pal.pick({TextureKind::wood, TextureKind::noise, TextureKind::concrete}), 0.003, false);
    } else if (kind < 0.5) {  // bench / low counter
      w = rng.uniform(1.0, 2.2), dep = rng.uniform(0.35, 0.55), h = rng.uniform(0.4, 0.95);
      mat = pal.material(pal.pick({TextureKind::wood, TextureKind::tiles, TextureKind::stone}), 0.003, false);
    } else if (kind < 0.7) {  // pillar
      w = rng.uniform(0.3, 0.6), dep = rng.uniform(0.15, 0.35), h = ceiling;
      mat = pal.material(pal.pick({TextureKind::concrete, TextureKind::stone, TextureKind::bricks}), 0.004, false);
    } else if (kind < 0.85) {  // door (thin, textured)
      w = rng.uniform(0.9, 1.3), dep = 0.06, h = std::min(ceiling - 0.1, rng.uniform(2.0, 2.3));
      mat = pal.material(pal.pick({TextureKind::wood, TextureKind::noise}), 0.002, false);
    } else {  // nothing
      x += rng.uniform(1.0, 3.0);
      continue;
    }
    dep = std::min(dep, max_depth);
    if (x + w > len - 0.3) break;
    const Vec2d c = a + d * (x + w / 2) + inward_n * (dep / 2 + 0.002);
    scene.add_box(Vec3d(c.x(), c.y(), h / 2), Vec3d(w / 2, dep / 2, h / 2), yaw, mat);
    x += w + rng.uniform(0.3, 3.0);
  }
}

/// Places independently moving boxes near the path (outside the camera's wander band).
inline void add_dynamic_bodies(Scene& scene, Palette& pal, Rng& rng, const Path& path, const SceneParams& p,
                               double lateral_room) {
  for (int k = 0; k < p.dynamic_objects; ++k) {
    DynamicBox b;
    const double half = rng.uniform(0.2, 0.4);
    b.half_extent = Vec3d(half, half * rng.uniform(0.7, 1.3), half * rng.uniform(0.7, 1.5));
    for (auto& m : b.materials)
      m = pal.material(pal.pick({TextureKind::bricks, TextureKind::noise, TextureKind::wood, TextureKind::stone}), 0.002,
                       false, 0.9, 1.3);
    const double s = p.dynamic_s0 + (p.dynamic_s1 - p.dynamic_s0) * (k + rng.uniform(0.2, 0.8)) / p.dynamic_objects;
    const Vec2d c = path.point(s);
    const Vec2d t = path.tangent(s);
    const Vec2d n(-t.y(), t.x());
    const double side = rng.uniform() < 0.5 ? -1.0 : 1.0;
    const double off = side * std::max(lateral_room, 0.4 + half * 1.5);
    const Vec2d cc = c + n * off;
    b.center0 = Vec3d(cc.x(), cc.y(), std::max(half + 0.05, p.camera_height + rng.uniform(-0.5, 0.3)));
    const double amp = rng.uniform(0.8, 2.0);
    b.amplitude = Vec3d(t.x() * amp, t.y() * amp, rng.uniform(-0.2, 0.2));
    b.omega = rng.uniform(0.7, 1.6);
    b.phase = rng.uniform(0.0, 6.283185307179586);
    b.yaw0 = rng.uniform(0.0, 6.283185307179586);
    b.yaw_rate = rng.uniform(-0.8, 0.8);
    scene.dynamics.push_back(b);
  }
}

inline Path corridor_ring(const SceneParams& p, Rng& rng, double& w, double& lx, double& ly) {
  w = rng.uniform(2.3, 3.0);
  const double aspect = rng.uniform(1.2, 2.0);
  ly = std::max(2.0 * w + 1.5, p.path_length / 2.0 / (1.0 + aspect));
  lx = std::max(ly, p.path_length / 2.0 - ly);
  return Path::rounded_rectangle(Vec2d::Zero(), lx, ly, 0.45 * w);
}

inline void build_corridors(BuiltScene& out, const SceneParams& p, Rng& rng) {
  Scene& sc = out.scene;
  Palette pal(sc, p, rng);
  double w = 0, lx = 0, ly = 0;
  out.path = corridor_ring(p, rng, w, lx, ly);
  const double H = rng.uniform(2.6, 3.2);
  out.ceiling_z = H;
  const int floor_m = pal.material(pal.pick({TextureKind::tiles, TextureKind::stone, TextureKind::wood, TextureKind::concrete}), 0.004, true);
  const int ceil_m = pal.material(pal.pick({TextureKind::tiles, TextureKind::concrete, TextureKind::noise}), 0.006, true, 0.9, 1.1);
  const Vec2d olo(-lx / 2 - w / 2, -ly / 2 - w / 2), ohi(lx / 2 + w / 2, ly / 2 + w / 2);
  const Vec2d ilo(-lx / 2 + w / 2, -ly / 2 + w / 2), ihi(lx / 2 - w / 2, ly / 2 - w / 2);
  sc.add_quad(make_quad(Vec3d(olo.x(), olo.y(), 0), Vec3d(ohi.x() - olo.x(), 0, 0), Vec3d(0, ohi.y() - olo.y(), 0), floor_m));
  sc.add_quad(make_quad(Vec3d(olo.x(), olo.y(), H), Vec3d(0, ohi.y() - olo.y(), 0), Vec3d(ohi.x() - olo.x(), 0, 0), ceil_m));
  auto wall_mat = [&] {
    return pal.material(pal.pick({TextureKind::concrete, TextureKind::noise, TextureKind::bricks, TextureKind::tiles,
                                  TextureKind::blank, TextureKind::stone}),
                        0.004, true);
  };
  add_rect_walls(sc, olo, ohi, 0, H, true, rng.uniform(3.0, 6.0), wall_mat);
  add_rect_walls(sc, ilo, ihi, 0, H, false, rng.uniform(3.0, 6.0), wall_mat);
  const double max_depth = std::max(0.05, w / 2 - p.clearance);
  // Outer walls (inward normals) and inner walls (outward normals), furnished.
  furnish_wall(sc, pal, rng, Vec2d(ohi.x(), olo.y()), olo, Vec2d(0, 1), max_depth, H);
  furnish_wall(sc, pal, rng, olo, Vec2d(olo.x(), ohi.y()), Vec2d(1, 0), max_depth, H);
  furnish_wall(sc, pal, rng, Vec2d(olo.x(), ohi.y()), ohi, Vec2d(0, -1), max_depth, H);
  furnish_wall(sc, pal, rng, ohi, Vec2d(ohi.x(), olo.y()), Vec2d(-1, 0), max_depth, H);
  furnish_wall(sc, pal, rng, ilo, Vec2d(ihi.x(), ilo.y()), Vec2d(0, -1), max_depth, H);
  furnish_wall(sc, pal, rng, Vec2d(ihi.x(), ilo.y()), ihi, Vec2d(1, 0), max_depth, H);
  furnish_wall(sc, pal, rng, ihi, Vec2d(ilo.x(), ihi.y()), Vec2d(0, 1), max_depth, H);
  furnish_wall(sc, pal, rng, Vec2d(ilo.x(), ihi.y()), ilo, Vec2d(-1, 0), max_depth, H);
  // Ceiling lamps and point lights along the centre-line.
  const int lamp_m = pal.material(TextureKind::blank, 0.01, false, 1.6, 1.8);
  for (double s = 0; s < out.path.length(); s += rng.uniform(4.0, 7.0)) {
    const Vec2d c = out.path.point(s);
    sc.add_box(Vec3d(c.x(), c.y(), H - 0.03), Vec3d(0.3, 0.15, 0.03), rng.uniform(0.0, 3.14), lamp_m, false);
    sc.lighting[0].points.push_back({Vec3d(c.x(), c.y(), H - 0.3), rng.uniform(0.5, 0.9), 2.5});
  }
  sc.lighting[0].ambient = 0.3;
}

inline void build_hall(BuiltScene& out, const SceneParams& p, Rng& rng) {
  Scene& sc = out.scene;
  Palette pal(sc, p, rng);
  const double aspect = rng.uniform(1.2, 1.8);
  const double ly = std::max(6.0, p.path_length / 2.0 / (1.0 + aspect));
  const double lx = std::max(ly, p.path_length / 2.0 - ly);
  out.path = Path::rounded_rectangle(Vec2d::Zero(), lx, ly, 0.3 * ly);
  const double margin = rng.uniform(2.5, 4.5) * p.scale;
  const double H = rng.uniform(4.0, 6.5) * std::sqrt(p.scale);
  out.ceiling_z = H;
  const Vec2d lo(-lx / 2 - margin, -ly / 2 - margin), hi(lx / 2 + margin, ly / 2 + margin);
  const int floor_m = pal.material(pal.pick({TextureKind::concrete, TextureKind::wood, TextureKind::tiles, TextureKind::stone}), 0.005, true);
  const int ceil_m = pal.material(pal.pick({TextureKind::noise, TextureKind::tiles, TextureKind::concrete}), 0.01, true);
  sc.add_quad(make_quad(Vec3d(lo.x(), lo.y(), 0), Vec3d(hi.x() - lo.x(), 0, 0), Vec3d(0, hi.y() - lo.y(), 0), floor_m));
  sc.add_quad(make_quad(Vec3d(lo.x(), lo.y(), H), Vec3d(0, hi.y() - lo.y(), 0), Vec3d(hi.x() - lo.x(), 0, 0), ceil_m));
  auto wall_mat = [&] {
    return pal.material(pal.pick({TextureKind::bricks, TextureKind::concrete, TextureKind::noise, TextureKind::stone}), 0.006, true);
  };
  add_rect_walls(sc, lo, hi, 0, H, true, rng.uniform(4.0, 8.0), wall_mat);
  const double wall_room = margin - p.clearance;
  furnish_wall(sc, pal, rng, Vec2d(hi.x(), lo.y()), lo, Vec2d(0, 1), wall_room, H);
  furnish_wall(sc, pal, rng, lo, Vec2d(lo.x(), hi.y()), Vec2d(1, 0), wall_room, H);
  furnish_wall(sc, pal, rng, Vec2d(lo.x(), hi.y()), hi, Vec2d(0, -1), wall_room, H);
  furnish_wall(sc, pal, rng, hi, Vec2d(hi.x(), lo.y()), Vec2d(-1, 0), wall_room, H);
  // Crates, shelves and pillars wherever they keep clear of the path.
  const int n_obj = static_cast<int>((hi - lo).prod() / 6.0);
  for (int i = 0; i < n_obj; ++i) {
    const Vec2d c(rng.uniform(lo.x() + 0.5, hi.x() - 0.5), rng.uniform(lo.y() + 0.5, hi.y() - 0.5));
    const double r = rng.uniform();
    Vec3d half;
    int mat;
    if (r < 0.5) {
      const double h = rng.uniform(0.25, 0.7);
      half = Vec3d(h, h * rng.uniform(0.6, 1.4), h * rng.uniform(0.6, 1.6));
      mat = pal.material(pal.pick({TextureKind::wood, TextureKind::noise, TextureKind::bricks}), 0.003, false);
    } else if (r < 0.8) {
      half = Vec3d(rng.uniform(0.8, 2.0), rng.uniform(0.3, 0.5), rng.uniform(0.9, 1.6));
      mat = pal.material(pal.pick({TextureKind::wood, TextureKind::tiles, TextureKind::stone}), 0.004, false);
    } else {
      half = Vec3d(0.25, 0.25, H / 2);
      mat = pal.material(pal.pick({TextureKind::concrete, TextureKind::stone}), 0.004, false);
    }
    if (out.path.distance(c) < p.clearance + half.head<2>().norm()) continue;
    sc.add_box(Vec3d(c.x(), c.y(), half.z()), half, rng.uniform(0.0, 3.14159), mat);
  }
  for (double x = lo.x() + 3; x < hi.x(); x += 6.0)
    for (double y = lo.y() + 3; y < hi.y(); y += 6.0) sc.lighting[0].points.push_back({Vec3d(x, y, H - 0.5), 0.5, 4.0});
  sc.lighting[0].ambient = 0.35;
}

inline void build_open(BuiltScene& out, const SceneParams& p, Rng& rng, bool forest) {
  Scene& sc = out.scene;
  Palette pal(sc, p, rng);
  const double R = p.path_length / 6.283185307179586;
  const double a = rng.uniform(1.0, 1.4);
  out.path = Path::wobbly_loop(Vec2d::Zero(), R * a, R / a, 0.12, rng);
  const double G = R * a + 150.0;
  const int ground_m = forest ? pal.material(pal.pick({TextureKind::foliage, TextureKind::grass}), 0.006, true)
                              : pal.material(pal.pick({TextureKind::grass, TextureKind::stone, TextureKind::noise}), 0.008, true);
  sc.add_quad(make_quad(Vec3d(-G, -G, 0), Vec3d(2 * G, 0, 0), Vec3d(0, 2 * G, 0), ground_m));
  // Sky: an emissive box far away (so every pixel has a finite depth).
  const int sky_m = pal.material(TextureKind::clouds, 0.8, false, 1.0, 1.1);
  const double S = G + 100.0;
  sc.add_room(Vec3d(-S, -S, -1.0), Vec3d(S, S, 120.0), sky_m, sky_m, true, 2 * S, [&](int) { return sky_m; });
  sc.quads.erase(sc.quads.end() - 6);  // the sky room's floor lies under the ground
  auto far_enough = [&](const Vec2d& c, double r) { return out.path.distance(c) >= p.clearance + r; };
  // Buildings (town) or big rocks (forest), in a band around the path.
  const int n_big = forest ? 6 : 22;
  for (int i = 0; i < n_big; ++i) {
    const double s = rng.uniform(0.0, out.path.length());
    const Vec2d base = out.path.point(s) + out.path.normal(s) * (rng.uniform() < 0.5 ? -1 : 1) * rng.uniform(8.0, 35.0);
    const Vec3d half(rng.uniform(3.0, 9.0), rng.uniform(3.0, 9.0), rng.uniform(3.0, 10.0) * (forest ? 0.3 : 1.0));
    if (!far_enough(base, half.head<2>().norm())) continue;
    const int mat = pal.material(forest ? TextureKind::stone : pal.pick({TextureKind::bricks, TextureKind::concrete, TextureKind::tiles}), 0.01, true);
    sc.add_box(Vec3d(base.x(), base.y(), half.z()), half, rng.uniform(0.0, 3.14), mat);
  }
  // Trees: trunk + canopy box; bushes and rocks; low walls.
  const int trunk_m = pal.material(TextureKind::wood, 0.003, false, 0.6, 0.8);
  // Forest: dense trees plus undergrowth (bushes, hedges) close to the path.
  const int n_trees = static_cast<int>(out.path.length() * (forest ? 5.0 : 0.6));
  for (int i = 0; i < n_trees; ++i) {
    const double s = rng.uniform(0.0, out.path.length());
    const double kind = rng.uniform();
    const bool undergrowth = forest && kind >= 0.45;
    const double dist = (undergrowth ? rng.uniform(0.0, 6.0) : forest ? rng.uniform(0.0, 15.0) : rng.uniform(0.0, 25.0)) +
                        p.clearance;
    const Vec2d c = out.path.point(s) + out.path.normal(s) * (rng.uniform() < 0.5 ? -1 : 1) * dist;
    const double canopy = rng.uniform(0.8, 2.2);
    const double trunk_h = rng.uniform(1.8, 3.5);
    if (undergrowth) {
      const double b = rng.uniform(0.3, 1.0);
      if (!far_enough(c, b * 1.45)) continue;
      const int m = pal.material(TextureKind::foliage, 0.006, false, 0.7, 1.3);
      sc.add_box(Vec3d(c.x(), c.y(), b * 0.9), Vec3d(b, b * rng.uniform(0.6, 1.4), b * 0.9), rng.uniform(0.0, 3.14), m);
    } else if (kind < 0.65) {
      if (!far_enough(c, canopy * 1.45)) continue;
      const double tr = rng.uniform(0.1, 0.25);
      sc.add_box(Vec3d(c.x(), c.y(), trunk_h / 2), Vec3d(tr, tr, trunk_h / 2), rng.uniform(0.0, 3.14), trunk_m);
      const int leaf_m = pal.material(TextureKind::foliage, 0.004, false, 0.7, 1.3);
      sc.add_box(Vec3d(c.x(), c.y(), trunk_h + canopy), Vec3d(canopy, canopy, canopy), rng.uniform(0.0, 3.14), leaf_m, false);
    } else if (kind < 0.85) {
      const double b = rng.uniform(0.3, 0.9);
      if (!far_enough(c, b * 1.45)) continue;
      const int m = pal.material(forest ? TextureKind::foliage : TextureKind::stone, 0.003, false);
      sc.add_box(Vec3d(c.x(), c.y(), b * 0.7), Vec3d(b, b * rng.uniform(0.6, 1.2), b * 0.7), rng.uniform(0.0, 3.14), m);
    } else if (!forest) {
      const double len = rng.uniform(2.0, 6.0);
      if (!far_enough(c, len * 0.6)) continue;
      const int m = pal.material(pal.pick({TextureKind::bricks, TextureKind::stone}), 0.003, false);
      const Vec2d t = out.path.tangent(s);
      sc.add_box(Vec3d(c.x(), c.y(), 0.5), Vec3d(len / 2, 0.15, 0.5), std::atan2(t.y(), t.x()), m);
    }
  }
  sc.lighting[0].ambient = forest ? 0.55 : 0.5;
  sc.lighting[0].sun = forest ? 0.45 : 0.6;
  sc.lighting[0].sun_direction = Vec3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.6, 1.5)).normalized();
}

}  // namespace detail

/// Builds the scene of kind `p.kind` and its centre-line; deterministic in (p, seed).
[[nodiscard]] inline BuiltScene build_scene(const SceneParams& p, std::uint64_t seed) {
  BuiltScene out;
  Rng rng(hash_coords(seed, 0x7363656E65ULL));
  switch (p.kind) {
    case SceneKind::corridors: detail::build_corridors(out, p, rng); break;
    case SceneKind::hall: detail::build_hall(out, p, rng); break;
    case SceneKind::outdoor: detail::build_open(out, p, rng, false); break;
    case SceneKind::forest: detail::build_open(out, p, rng, true); break;
  }
  {
    Rng drng = rng.fork(0x64796EULL);
    detail::Palette pal(out.scene, p, drng);
    detail::add_dynamic_bodies(out.scene, pal, drng, out.path, p, p.clearance);
  }
  // Lighting state 1: the abrupt illumination change — dimmer, with every other light switched off
  // and a different sun.
  Lighting changed = out.scene.lighting[0];
  changed.ambient *= p.light_change_gain;
  changed.sun *= p.light_change_gain * 0.8;
  changed.points.clear();
  for (std::size_t i = 0; i < out.scene.lighting[0].points.size(); i += 2) {
    PointLight l = out.scene.lighting[0].points[i];
    l.intensity *= 1.3;
    changed.points.push_back(l);
  }
  out.scene.lighting[1] = changed;
  out.scene.bake_lighting(0.5);
  return out;
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE

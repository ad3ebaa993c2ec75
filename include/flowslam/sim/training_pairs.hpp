// SPDX-License-Identifier: BSD-3-Clause
// flowslam/sim: training pairs for the flow network — random crops (image pair, flow, mask) from random
// rendered scenes, random homographies and layered scenes, streamed to .npy shards.
#pragma once

#include <algorithm>
#include <cstring>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/core/error.hpp"
#include "flowslam/sim/ground_truth.hpp"
#include "flowslam/sim/npy.hpp"
#include "flowslam/sim/random.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"
#include "flowslam/sim/texture.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace sim {

/// One training sample: two 8-bit gray crops, forward flow image1 → image2 (CV_32FC2, 0 where invalid)
/// and its mask (CV_8U, 1 = valid).
struct TrainingPair {
  cv::Mat image1, image2, flow, mask;
  int source = 0;  ///< 0 rendered scene, 1 homography, 2 layered
};

struct TrainingPairOptions {
  int pairs = 1000;
  int pairs_per_shard = 256;
  int crop_width = 256;
  int crop_height = 192;
  std::uint64_t seed = 1;
  double frac_homography = 0.25;   ///< share of homography pairs
  double frac_layered = 0.25;      ///< share of layered pairs (rest: rendered scenes)
  int pairs_per_scene = 16;        ///< rendered pairs drawn from one random scene before building another
  int texture_size = 256;
  /// Optional photographs (CV_32F in [0, 1], texture_size × texture_size, e.g. load_texture_folder): with them a
  /// homography or layered texture is a photograph with probability image_texture_fraction, and the rendered scenes
  /// use them as SceneParams::image_textures. Without them the pairs are bit-identical to a generator without the
  /// field (no random number is drawn for the choice).
  std::vector<cv::Mat> image_textures;
  double image_texture_fraction = 0.5;
  std::function<void(int, int)> progress;
};

/// Draws training pairs deterministically from (options, seed); pair k depends only on k and the seed.
class TrainingPairGenerator {
 public:
  explicit TrainingPairGenerator(TrainingPairOptions opt) : opt_(std::move(opt)) {}

  [[nodiscard]] TrainingPair pair(int k) {
    Rng rng(hash_coords(opt_.seed, 0x7061697273ULL, static_cast<std::uint64_t>(k)));
    const double r = rng.uniform();
    if (r < opt_.frac_homography) return homography_pair(rng);
    if (r < opt_.frac_homography + opt_.frac_layered) return layered_pair(rng);
    return scene_pair(k, rng);
  }

 private:
  [[nodiscard]] cv::Mat random_texture(Rng& rng, int size) const {
    static constexpr TextureKind kinds[] = {TextureKind::noise, TextureKind::stone, TextureKind::bricks, TextureKind::tiles,
                                            TextureKind::wood, TextureKind::foliage, TextureKind::grass, TextureKind::concrete};
    if (!opt_.image_textures.empty() && rng.uniform() < opt_.image_texture_fraction) {
      const cv::Mat& photo =
          opt_.image_textures[static_cast<std::size_t>(rng.uniform_int(0, static_cast<int>(opt_.image_textures.size()) - 1))];
      if (photo.rows == size && photo.cols == size) return photo.clone();
      cv::Mat t;
      cv::resize(photo, t, cv::Size(size, size), 0, 0, cv::INTER_AREA);
      return t;
    }
    cv::Mat t = make_texture(kinds[rng.uniform_int(0, 7)], size, rng.next());
    return t;
  }

  /// A random homography near identity scaled by `strength` (pixels of corner displacement).
  [[nodiscard]] static cv::Mat random_homography(Rng& rng, int w, int h, double strength) {
    std::vector<cv::Point2f> src = {{0, 0}, {static_cast<float>(w), 0}, {static_cast<float>(w), static_cast<float>(h)}, {0, static_cast<float>(h)}};
    std::vector<cv::Point2f> dst;
    const double tx = rng.uniform(-strength, strength), ty = rng.uniform(-strength, strength);
    for (const auto& p : src)
      dst.emplace_back(static_cast<float>(p.x + tx + rng.uniform(-strength, strength) * 0.5),
                       static_cast<float>(p.y + ty + rng.uniform(-strength, strength) * 0.5));
    return cv::getPerspectiveTransform(src, dst);
  }

  [[nodiscard]] static cv::Mat to_u8(const cv::Mat& f, double gain, double bias) {
    cv::Mat u;
    f.convertTo(u, CV_8U, 255.0 * gain, 255.0 * bias);
    return u;
  }

  /// image1 = warp(texture, H1), image2 = warp(texture, H2); flow(x) = H2 H1⁻¹ x − x (Hartley–Zisserman §2.3).
  TrainingPair homography_pair(Rng& rng) {
    const int w = opt_.crop_width, h = opt_.crop_height;
    const cv::Mat tex = random_texture(rng, opt_.texture_size);
    cv::Mat big;
    cv::resize(tex, big, cv::Size(), 2.0, 2.0, cv::INTER_LINEAR);
    const cv::Mat H1 = random_homography(rng, w, h, 20.0);
    const double strength = rng.uniform() < 0.5 ? rng.uniform(1.0, 8.0) : rng.uniform(8.0, 64.0);
    const cv::Mat Hrel = random_homography(rng, w, h, strength);
    const cv::Mat H2 = Hrel * H1;
    TrainingPair p;
    p.source = 1;
    cv::Mat i1, i2;
    cv::warpPerspective(big, i1, H1, cv::Size(w, h), cv::INTER_LINEAR, cv::BORDER_REFLECT101);
    cv::warpPerspective(big, i2, H2, cv::Size(w, h), cv::INTER_LINEAR, cv::BORDER_REFLECT101);
    p.image1 = to_u8(i1, 1.0, 0.0);
    p.image2 = to_u8(i2, 1.0, 0.0);
    p.flow.create(h, w, CV_32FC2);
    p.mask.create(h, w, CV_8U);
    const cv::Matx33d M(reinterpret_cast<const double*>(Hrel.data));
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        const cv::Vec3d q = M * cv::Vec3d(u, v, 1.0);
        const double u2 = q[0] / q[2], v2 = q[1] / q[2];
        const bool ok = q[2] > 0 && u2 >= 0 && u2 <= w - 1 && v2 >= 0 && v2 <= h - 1;
        p.flow.at<cv::Vec2f>(v, u) = ok ? cv::Vec2f(static_cast<float>(u2 - u), static_cast<float>(v2 - v)) : cv::Vec2f(0, 0);
        p.mask.at<std::uint8_t>(v, u) = ok ? 1 : 0;
      }
    return p;
  }

  /// Background homography plus 1–3 textured elliptic layers with their own affine motions; a pixel is
  /// valid when its layer is also the top layer at its target in image2.
  TrainingPair layered_pair(Rng& rng) {
    const int w = opt_.crop_width, h = opt_.crop_height;
    const int n_layers = rng.uniform_int(1, 3);
    std::vector<cv::Mat> A1(static_cast<std::size_t>(n_layers) + 1), A2(A1.size());  // 2×3 affine warps texture → image
    std::vector<MipTexture> tex(A1.size());
    std::vector<float> lod(A1.size());
    for (std::size_t l = 0; l < A1.size(); ++l) {
      tex[l] = MipTexture(random_texture(rng, opt_.texture_size));
      const double ang = rng.uniform(-3.14159, 3.14159), sc = rng.uniform(0.6, 1.6);
      lod[l] = static_cast<float>(std::log2(1.0 / sc));
      A1[l] = cv::getRotationMatrix2D(cv::Point2f(static_cast<float>(rng.uniform(0, w)), static_cast<float>(rng.uniform(0, h))), ang * 57.3, sc);
      const double mstr = l == 0 ? rng.uniform(0.0, 16.0) : rng.uniform(2.0, 40.0);
      cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(static_cast<float>(w / 2), static_cast<float>(h / 2)), rng.uniform(-8, 8),
                                          rng.uniform(0.92, 1.08));
      M.at<double>(0, 2) += rng.uniform(-mstr, mstr);
      M.at<double>(1, 2) += rng.uniform(-mstr, mstr);
      cv::Mat M3 = cv::Mat::eye(3, 3, CV_64F), A3 = cv::Mat::eye(3, 3, CV_64F);
      M.copyTo(M3(cv::Rect(0, 0, 3, 2)));
      A1[l].copyTo(A3(cv::Rect(0, 0, 3, 2)));
      const cv::Mat prod = M3 * A3;
      A2[l] = prod(cv::Rect(0, 0, 3, 2)).clone();
    }
    // Layer shapes: ellipses in texture coordinates (layer 0 = full background).
    std::vector<cv::Vec4d> ell(A1.size());
    for (std::size_t l = 1; l < A1.size(); ++l)
      ell[l] = cv::Vec4d(rng.uniform(40, opt_.texture_size - 40.0), rng.uniform(40, opt_.texture_size - 40.0),
                         rng.uniform(20, 70), rng.uniform(20, 70));
    auto inside = [&](std::size_t l, double x, double y) {
      if (l == 0) return true;
      const double dx = (x - ell[l][0]) / ell[l][2], dy = (y - ell[l][1]) / ell[l][3];
      return dx * dx + dy * dy <= 1.0;
    };
    auto render = [&](const std::vector<cv::Mat>& A, cv::Mat& img, cv::Mat& id) {
      img.create(h, w, CV_32F);
      id.create(h, w, CV_8U);
      std::vector<cv::Mat> inv(A.size());
      for (std::size_t l = 0; l < A.size(); ++l) cv::invertAffineTransform(A[l], inv[l]);
      for (int v = 0; v < h; ++v)
        for (int u = 0; u < w; ++u) {
          for (std::size_t l = A.size(); l-- > 0;) {
            const double x = inv[l].at<double>(0, 0) * u + inv[l].at<double>(0, 1) * v + inv[l].at<double>(0, 2);
            const double y = inv[l].at<double>(1, 0) * u + inv[l].at<double>(1, 1) * v + inv[l].at<double>(1, 2);
            if (!inside(l, x, y)) continue;
            img.at<float>(v, u) = tex[l].sample(static_cast<float>(x) + 0.5f, static_cast<float>(y) + 0.5f, lod[l]);
            id.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(l);
            break;
          }
        }
    };
    cv::Mat f1, f2, id1, id2;
    render(A1, f1, id1);
    render(A2, f2, id2);
    TrainingPair p;
    p.source = 2;
    p.image1 = to_u8(f1, 1.0, 0.0);
    p.image2 = to_u8(f2, 1.0, 0.0);
    p.flow.create(h, w, CV_32FC2);
    p.mask.create(h, w, CV_8U);
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        const std::size_t l = id1.at<std::uint8_t>(v, u);
        cv::Mat inv;
        cv::invertAffineTransform(A1[l], inv);
        const double x = inv.at<double>(0, 0) * u + inv.at<double>(0, 1) * v + inv.at<double>(0, 2);
        const double y = inv.at<double>(1, 0) * u + inv.at<double>(1, 1) * v + inv.at<double>(1, 2);
        const double u2 = A2[l].at<double>(0, 0) * x + A2[l].at<double>(0, 1) * y + A2[l].at<double>(0, 2);
        const double v2 = A2[l].at<double>(1, 0) * x + A2[l].at<double>(1, 1) * y + A2[l].at<double>(1, 2);
        bool ok = u2 >= 0 && u2 <= w - 1 && v2 >= 0 && v2 <= h - 1;
        if (ok) ok = id2.at<std::uint8_t>(static_cast<int>(std::lround(v2)), static_cast<int>(std::lround(u2))) == l;
        p.flow.at<cv::Vec2f>(v, u) = ok ? cv::Vec2f(static_cast<float>(u2 - u), static_cast<float>(v2 - v)) : cv::Vec2f(0, 0);
        p.mask.at<std::uint8_t>(v, u) = ok ? 1 : 0;
      }
    return p;
  }

  /// A crop of a random suite-like sequence: render directly at crop size with a shifted principal
  /// point (identical to cropping a 640×480 render), frames 1–3 apart.
  TrainingPair scene_pair(int k, Rng& rng) {
    const int scene_id = k / std::max(1, opt_.pairs_per_scene);
    if (!gen_ || scene_id != scene_id_) {
      Rng srng(hash_coords(opt_.seed, 0x7363656E6573ULL, static_cast<std::uint64_t>(scene_id)));
      std::vector<SequenceSpec> all = suite(kTartanLikeSuite);
      for (auto& s : suite(kFpvLikeSuite)) all.push_back(s);
      SequenceSpec s = all[static_cast<std::size_t>(srng.uniform_int(0, static_cast<int>(all.size()) - 1))];
      s.seed = srng.next();
      s.scene.texture_size = opt_.texture_size;
      s.scene.image_textures = opt_.image_textures;
      s.scene.dynamic_objects = srng.uniform() < 0.3 ? 3 : 0;
      s.camera.width = opt_.crop_width;
      s.camera.height = opt_.crop_height;
      // A crop window at (x0, y0) of the 640×480 image is a camera with the principal point moved by −(x0, y0).
      const int x0 = srng.uniform_int(0, std::max(0, 640 - opt_.crop_width));
      const int y0 = srng.uniform_int(0, std::max(0, 480 - opt_.crop_height));
      s.camera.cx = 320.0 - x0;
      s.camera.cy = 240.0 - y0;
      gen_ = std::make_unique<SequenceGenerator>(s);
      scene_id_ = scene_id;
    }
    const int gap = rng.uniform_int(1, 3);
    const int i = rng.uniform_int(0, gen_->size() - 1 - gap);
    const SimFrame a = gen_->render(i), b = gen_->render(i + gap);
    const FlowGt gt = gen_->flow(a, b);
    return TrainingPair{a.image, b.image, gt.flow, gt.mask, 0};
  }

  TrainingPairOptions opt_;
  std::unique_ptr<SequenceGenerator> gen_;
  int scene_id_ = -1;
};

/// Streams opt.pairs pairs into `dir`: shard_%05d_{image1,image2,mask}.npy (N×H×W uint8),
/// shard_%05d_flow.npy (N×H×W×2 float32), shard_%05d_source.npy (N uint8) and index.txt (one line per
/// shard: "name count"). Memory holds one shard at a time.
inline void write_training_shards(const std::filesystem::path& dir, const TrainingPairOptions& opt) {
  std::filesystem::create_directories(dir);
  TrainingPairGenerator gen(opt);
  const auto W = static_cast<std::size_t>(opt.crop_width), H = static_cast<std::size_t>(opt.crop_height);
  std::ofstream index(dir / "index.txt");
  if (!index) throw Error("cannot write " + (dir / "index.txt").string());
  int done = 0;
  for (int shard = 0; done < opt.pairs; ++shard) {
    const int n = std::min(opt.pairs_per_shard, opt.pairs - done);
    std::vector<std::uint8_t> i1(n * H * W), i2(n * H * W), mk(n * H * W), src(static_cast<std::size_t>(n));
    std::vector<float> fl(n * H * W * 2);
    for (int k = 0; k < n; ++k) {
      const TrainingPair p = gen.pair(done + k);
      const std::size_t o = static_cast<std::size_t>(k) * H * W;
      std::copy(p.image1.datastart, p.image1.dataend, i1.begin() + static_cast<std::ptrdiff_t>(o));
      std::copy(p.image2.datastart, p.image2.dataend, i2.begin() + static_cast<std::ptrdiff_t>(o));
      std::copy(p.mask.datastart, p.mask.dataend, mk.begin() + static_cast<std::ptrdiff_t>(o));
      std::memcpy(fl.data() + 2 * o, p.flow.data, H * W * 2 * sizeof(float));
      src[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(p.source);
      if (opt.progress) opt.progress(done + k + 1, opt.pairs);
    }
    char name[32];
    std::snprintf(name, sizeof name, "shard_%05d", shard);
    const std::vector<std::size_t> shp = {static_cast<std::size_t>(n), H, W};
    write_npy_raw(dir / (std::string(name) + "_image1.npy"), "|u1", shp, i1.data(), i1.size());
    write_npy_raw(dir / (std::string(name) + "_image2.npy"), "|u1", shp, i2.data(), i2.size());
    write_npy_raw(dir / (std::string(name) + "_mask.npy"), "|u1", shp, mk.data(), mk.size());
    write_npy_raw(dir / (std::string(name) + "_flow.npy"), "<f4", {static_cast<std::size_t>(n), H, W, 2}, fl.data(),
                  fl.size() * sizeof(float));
    write_npy_raw(dir / (std::string(name) + "_source.npy"), "|u1", {static_cast<std::size_t>(n)}, src.data(), src.size());
    index << name << " " << n << "\n";
    done += n;
  }
}

}  // namespace sim
FLOWSLAM_END_NAMESPACE

// SPDX-License-Identifier: BSD-3-Clause
// flowslam/flow: FlowGRUNet, the C++ FlowGRU flow network (tools/training/flowgru.py) on the nn/ Eigen kernels.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "flowslam/core/detail/json.hpp"
#include "flowslam/core/error.hpp"
#include "flowslam/flow/flow_estimator.hpp"
#include "flowslam/flow/flow_field.hpp"
#include "flowslam/nn/basic_encoder.hpp"
#include "flowslam/nn/correlation.hpp"
#include "flowslam/nn/layers/activations.hpp"
#include "flowslam/nn/layers/conv2d.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// Hyper-parameters of a FlowGRU network, `FlowGRUConfig` of tools/training/flowgru.py (stored as JSON in the
/// weight file's `__metadata__["config"]`). Defaults: FlowGRU-S.
struct FlowGRUConfig {
  std::string name = "flowgru_s";
  std::array<Index, 3> widths{16, 16, 32};  ///< e1, e2, e3/e4 channels
  Index feat_dim = 32;                      ///< D, matching features
  Index hidden_dim = 32;
  Index context_dim = 16;
  Index corr_enc = 32;
  Index flow_enc = 16;
  Index motion_dim = 32;                    ///< motion features including the 2 raw flow channels
  Index head_dim = 32;
  int levels = 3;
  int radius = 3;
  int downsample = 2;                       ///< box downsampling of the full-resolution frame
  /// Matching features: "own" (the encoder's fhead) or "droid_fnet" (DROID-SLAM's frozen BasicEncoder fnet, 128-d,
  /// unit-normalised like ours; its weights come from FlowGRUOptions::droid_fnet, never from our file).
  std::string matcher = "own";

  /// Full-resolution pixels per grid cell (8 · downsample).
  [[nodiscard]] int scale() const noexcept { return 8 * downsample; }
  [[nodiscard]] Index corr_channels() const noexcept { return levels * (2 * radius + 1) * (2 * radius + 1); }
  [[nodiscard]] bool droid_matcher() const noexcept { return matcher == "droid_fnet"; }
};

/// Inference settings of FlowGRUNet.
struct FlowGRUOptions {
  /// Iteration cap (the paper's 20, §III of "Why does Deep Learning Improve Visual SLAM?").
  int max_iterations = 20;
  /// Stop after the iteration whose mean revision ‖Δ‖ is below this, in full-resolution px (the paper's 0.0625 cells
  /// of an 8-px grid; flowgru.py STOP_PX). With `stop_rule = false` exactly `max_iterations` are run.
  double stop_px = 0.5;
  bool stop_rule = true;
  /// Optional pool (not owned) for the kernels; null = the calling thread only (the default).
  ThreadPool* pool = nullptr;
  /// DROID's feature encoder (`droid_fnet.safetensors` of ../shared/data/weights/droid_encoders), read at
  /// construction by a network whose config's matcher is "droid_fnet" (models/flow_droid); ignored by the others.
  std::filesystem::path droid_fnet;
};

namespace detail {
/// One output position of PyTorch's bilinear `F.interpolate(scale_factor = f, align_corners = False)`:
/// src = max((u + ½)/f − ½, 0), i0 = ⌊src⌋, i1 = min(i0 + 1, n − 1), weight of i1 = src − i0.
struct UpsampleTap {
  Index i0 = 0;
  Index i1 = 0;
  float w1 = 0.0f;
};
inline std::vector<UpsampleTap> upsample_taps(Index in, Index factor) {
  std::vector<UpsampleTap> taps(static_cast<std::size_t>(in * factor));
  const float inv = 1.0f / static_cast<float>(factor);
  for (Index u = 0; u < in * factor; ++u) {
    const float src = std::max((static_cast<float>(u) + 0.5f) * inv - 0.5f, 0.0f);
    const Index i0 = std::min(static_cast<Index>(src), in - 1);
    taps[static_cast<std::size_t>(u)] = {i0, std::min(i0 + 1, in - 1), src - static_cast<float>(i0)};
  }
  return taps;
}
/// dst (H × W) = value_scale · bilinear upsampling of src (h × w) with precomputed taps. Separable: each source row
/// is interpolated along x once into `rows` (h × W scratch), then every output row blends two of those rows — a
/// vectorised pass; the per-pixel four-tap form recomputed each source row's x-interpolation for all 8·ds output
/// rows that use it.
inline void upsample_plane(const float* src, Index h, Index w, const std::vector<UpsampleTap>& tx,
                           const std::vector<UpsampleTap>& ty, float value_scale, std::vector<float>& rows, float* dst) {
  const auto W = static_cast<Index>(tx.size());
  rows.resize(static_cast<std::size_t>(h * W));
  for (Index y = 0; y < h; ++y) {
    const float* r = src + y * w;
    float* out = rows.data() + y * W;
    for (Index ox = 0; ox < W; ++ox) {
      const UpsampleTap& s = tx[static_cast<std::size_t>(ox)];
      out[ox] = (1.0f - s.w1) * r[s.i0] + s.w1 * r[s.i1];
    }
  }
  using Row = Eigen::Map<const Eigen::ArrayXf>;
  for (std::size_t oy = 0; oy < ty.size(); ++oy) {
    const UpsampleTap& t = ty[oy];
    const Row r0(rows.data() + t.i0 * W, W);
    const Row r1(rows.data() + t.i1 * W, W);
    Eigen::Map<Eigen::ArrayXf>(dst + static_cast<Index>(oy) * W, W) = value_scale * ((1.0f - t.w1) * r0 + t.w1 * r1);
  }
}
}  // namespace detail

/// FlowGRU (flowslam's small RAFT/DROID-style flow network; architecture: tools/training/flowgru.py and
/// docs/training.md "Architecture spec", design: ../shared/docs/reference/flow-network.md §3), computed exactly as
/// the PyTorch definition computes it, on the nn/ kernels (im2col + Eigen GEBP GEMM, CorrPyramid).
///
/// Per frame (`prepare`): box-downsample the 8-bit gray frame by `downsample`, x = 2·g/255 − 1, encoder e1–e4 →
/// unit-norm matching features (D × H/8·ds) and the context split (hidden0 = tanh, context = ReLU); computed for every
/// frame so that it can be a source or a target. Per pair (`estimate`): all-pairs correlation √D·f1ᵀf2, a pyramid
/// of `levels` 2×2-pooled levels, the pixel-centre lookup of radius r (CorrLookupAlignment::kPixelCentre), then
/// ConvGRU iterations from the null-flow prior (coords1 = coords0) until the mean revision is below `stop_px` or
/// `max_iterations`, and bilinear upsampling to full resolution (align_corners = False). Confidence per axis:
/// c = exp(−b/b0), b = exp(clamp(log b, −3, 5)) the predicted Laplace scale of the error in px and b0 = 2/ln(1/0.3),
/// so c > 0.3 ⟺ b < 2 px (flowgru.py `confidence_from_logb`).
///
/// **Prior network (a coarse-to-fine cascade, optional).** With `set_prior(coarse)`, `prepare` also encodes the frame
/// with the coarse network, and `estimate` first runs the coarse network from the null flow, upsamples its grid flow
/// bilinearly to this network's grid (align_corners = False, values × the cell ratio) and starts this network's GRU
/// there instead of at the null flow — RAFT's warm start, with the warm flow from a coarser network of the same pair
/// rather than from the previous pair. The pair as a whole still starts from the null prior (no motion model). The
/// coarse grid's 16-px cells propagate flow into textureless regions twice as far per GRU step as the 8-px grid.
/// The confidence, `iterations`, `revisions()` and `flops()` are this network's; `prior()` exposes the coarse one's.
///
/// **DROID's matching features (config matcher "droid_fnet", models/flow_droid).** The correlation is built from
/// DROID-SLAM's frozen feature encoder (BasicEncoder fnet, 128-d at 1/8, trained on TartanAir) run on the gray input
/// replicated into R, G, B, unit-normalised per cell; the context and hidden state stay this network's, and the volume
/// keeps the √feat_dim scale the update block was trained with. DROID's weights are read from
/// `FlowGRUOptions::droid_fnet` (never stored with ours); the encoder costs about 170 ms per 640×480 frame.
///
/// After the first pair of a given size, `prepare(gray, out)` and `estimate(from, to, out)` allocate nothing (all
/// buffers are members or come from the Workspace); one thread unless a pool is given.
class FlowGRUNet {
 public:
  using Scalar = float;
  static constexpr float kLogBMin = -3.0f;  ///< flowgru.py LOGB_MIN
  static constexpr float kLogBMax = 5.0f;   ///< flowgru.py LOGB_MAX
  static constexpr float kNormEps = 1e-6f;  ///< flowgru.py NORM_EPS
  /// b0 = 2 / ln(1/0.3) px: c = 0.3 ⟺ b = 2 px (the paper's local-mapping confidence gate; kConfidenceB0).
  static inline const float kB0 = kConfidenceB0;

  /// What `prepare` computes for one frame: matching features and the context split on the 1/(8·ds) grid.
  struct FrameFeatures {
    int width = 0;   ///< full-resolution size of the frame
    int height = 0;
    Tensor3<float> fmap;     ///< (D, h, w), unit norm per cell
    Tensor3<float> hidden0;  ///< (hidden, h, w), tanh
    Tensor3<float> context;  ///< (context, h, w), ReLU
    /// The prior network's features of the same frame (null without a prior). `prepare(gray, out)` reuses it in place
    /// unless a copy of `out` shares it.
    std::shared_ptr<FrameFeatures> prior;
  };

  FlowGRUNet() = default;
  FlowGRUNet(const FlowGRUNet&) = delete;
  FlowGRUNet& operator=(const FlowGRUNet&) = delete;

  /// Loads the weights (and the config from `__metadata__["config"]`, FlowGRU-S when absent) from a safetensors
  /// file written by tools/training/export.py; every tensor's shape is checked (a clear error names the tensor).
  explicit FlowGRUNet(const std::filesystem::path& weights, FlowGRUOptions options = {})
      : FlowGRUNet(SafeTensors::load(weights), options) {}
  explicit FlowGRUNet(const SafeTensors& file, FlowGRUOptions options = {}) : options_(options), ws_(options.pool) {
    cfg_ = parse_config(file);
    load(file);
    if (cfg_.droid_matcher()) {
      if (options_.droid_fnet.empty())
        throw Error(file.source() + ": " + cfg_.name + " matches with DROID's feature encoder: give its weights " +
                    "(FlowGRUOptions::droid_fnet, --droid-fnet ../shared/data/weights/droid_encoders/droid_fnet.safetensors)");
      matcher_ = BasicEncoder<float>::load(options_.droid_fnet, NormKind::kInstance);
    }
    revisions_.reserve(static_cast<std::size_t>(std::max(options_.max_iterations, 1)) + 1);
  }

  [[nodiscard]] const FlowGRUConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] const FlowGRUOptions& options() const noexcept { return options_; }
  /// Changes the iteration settings (the pool is fixed at construction).
  void set_iterations(int max_iterations, bool stop_rule, double stop_px = 0.5) {
    if (max_iterations < 1) throw Error("FlowGRUNet: max_iterations must be ≥ 1");
    options_.max_iterations = max_iterations;
    options_.stop_rule = stop_rule;
    options_.stop_px = stop_px;
    revisions_.reserve(static_cast<std::size_t>(max_iterations) + 1);
  }
  /// Makes `coarse` this network's prior (see the class comment; null removes it). Its cells must be a whole multiple
  /// of this network's (FlowGRU-S, 16 px, before the fine grid's 8 px: ratio 2).
  void set_prior(std::unique_ptr<FlowGRUNet> coarse) {
    if (coarse && (coarse->cfg_.scale() < cfg_.scale() || coarse->cfg_.scale() % cfg_.scale() != 0))
      throw Error("FlowGRUNet::set_prior: the prior's cells (" + std::to_string(coarse->cfg_.scale()) +
                  " px) are not a whole multiple of this network's (" + std::to_string(cfg_.scale()) + " px)");
    prior_ = std::move(coarse);
  }
  [[nodiscard]] const FlowGRUNet* prior() const noexcept { return prior_.get(); }
  [[nodiscard]] FlowGRUNet* prior() noexcept { return prior_.get(); }
  /// Training step recorded in the file's metadata (−1 when absent).
  [[nodiscard]] long step() const noexcept { return step_; }

  /// Encodes one 8-bit gray frame; its size must be a multiple of 8·downsample (640×480 for FlowGRU-S ✓).
  [[nodiscard]] FrameFeatures prepare(const GrayImageView& gray) {
    FrameFeatures f;
    prepare(gray, f);
    return f;
  }
  void prepare(const GrayImageView& gray, FrameFeatures& out) {
    if (gray.empty()) throw Error("FlowGRUNet::prepare: empty image");
    const int m = cfg_.scale();
    if (gray.width % m != 0 || gray.height % m != 0)
      throw Error("FlowGRUNet::prepare: a " + std::to_string(gray.width) + "×" + std::to_string(gray.height) +
                  " frame is not a multiple of " + std::to_string(m) + " px (8 × downsample " +
                  std::to_string(cfg_.downsample) + ")");
    const int ds = cfg_.downsample;
    const Index hin = gray.height / ds;
    const Index win = gray.width / ds;
    ensure_shape(input_, 1, hin, win);
    // flowgru.prepare_input: g = u8/255 (float32), avg_pool2d(g, ds), x = 2g − 1.
    const float inv_area = 1.0f / static_cast<float>(ds * ds);
    for (Index y = 0; y < hin; ++y) {
      for (Index x = 0; x < win; ++x) {
        float sum = 0.0f;
        for (int i = 0; i < ds; ++i)
          for (int j = 0; j < ds; ++j)
            sum += static_cast<float>(gray.at(static_cast<int>(x) * ds + j, static_cast<int>(y) * ds + i)) / 255.0f;
        input_(0, y, x) = 2.0f * (sum * inv_area) - 1.0f;
      }
    }
    e1_.forward(cview(input_), t1_, ws_);
    e2_.forward(cview(t1_), t2_, ws_);
    e3_.forward(cview(t2_), t3_, ws_);
    e4_.forward(cview(t3_), t4_, ws_);
    {  // y = ReLU(y + e4(y))
      Eigen::Map<Eigen::ArrayXf> a(t4_.data(), t4_.size());
      a = (a + Eigen::Map<const Eigen::ArrayXf>(t3_.data(), t3_.size())).max(0.0f);
    }
    const Index gh = t4_.dimension(1);
    const Index gw = t4_.dimension(2);
    const Index n = gh * gw;
    if (matcher_) {  // droid_fnet.py: g = (x + 1)/2 replicated into R, G, B, then (g − mean_c)/std_c
      ensure_shape(droid_input_, 3, hin, win);
      for (Index c = 0; c < 3; ++c) {
        const auto k = static_cast<std::size_t>(c);
        Eigen::Map<Eigen::ArrayXf>(droid_input_.data() + c * hin * win, hin * win) =
            ((Eigen::Map<const Eigen::ArrayXf>(input_.data(), hin * win) + 1.0f) * 0.5f - kDroidMeanRgb[k]) / kDroidStdRgb[k];
      }
      matcher_->forward(cview(droid_input_), out.fmap, ws_);
      if (out.fmap.dimension(1) != gh || out.fmap.dimension(2) != gw)
        throw Error("FlowGRUNet::prepare: DROID's features are not on the " + std::to_string(gw) + "×" + std::to_string(gh) + " grid");
    } else {
      fhead_.forward(cview(t4_), out.fmap, ws_);
    }
    {  // f / max(‖f‖₂, eps) per cell
      const Index dims = out.fmap.dimension(0);
      norm_.resize(static_cast<std::size_t>(n));
      std::fill(norm_.begin(), norm_.end(), 0.0f);
      float* f = out.fmap.data();
      for (Index d = 0; d < dims; ++d)
        for (Index p = 0; p < n; ++p) norm_[static_cast<std::size_t>(p)] += f[d * n + p] * f[d * n + p];
      for (Index p = 0; p < n; ++p) norm_[static_cast<std::size_t>(p)] = 1.0f / std::max(std::sqrt(norm_[static_cast<std::size_t>(p)]), kNormEps);
      for (Index d = 0; d < dims; ++d)
        for (Index p = 0; p < n; ++p) f[d * n + p] *= norm_[static_cast<std::size_t>(p)];
    }
    chead_.forward(cview(t4_), tc_, ws_);
    ensure_shape(out.hidden0, cfg_.hidden_dim, gh, gw);
    ensure_shape(out.context, cfg_.context_dim, gh, gw);
    const Index hn = cfg_.hidden_dim * n;
    Eigen::Map<Eigen::ArrayXf>(out.hidden0.data(), hn) = Eigen::Map<const Eigen::ArrayXf>(tc_.data(), hn).tanh();
    Eigen::Map<Eigen::ArrayXf>(out.context.data(), cfg_.context_dim * n) =
        Eigen::Map<const Eigen::ArrayXf>(tc_.data() + hn, cfg_.context_dim * n).max(0.0f);
    out.width = gray.width;
    out.height = gray.height;
    if (prior_) {
      if (!out.prior || out.prior.use_count() > 1) out.prior = std::make_shared<FrameFeatures>();
      prior_->prepare(gray, *out.prior);
    } else {
      out.prior.reset();
    }
  }

  /// Flow `from` → `to` (see the class comment).
  [[nodiscard]] FlowField estimate(const FrameFeatures& from, const FrameFeatures& to) {
    FlowField f;
    estimate(from, to, f);
    return f;
  }
  void estimate(const FrameFeatures& from, const FrameFeatures& to, FlowField& out) {
    if (from.width != to.width || from.height != to.height || from.fmap.size() == 0 || to.fmap.size() == 0)
      throw Error("FlowGRUNet::estimate: frames of different sizes (or unprepared features): " +
                  std::to_string(from.width) + "×" + std::to_string(from.height) + " vs " + std::to_string(to.width) +
                  "×" + std::to_string(to.height));
    run_grid(from, to, prior_flow(from, to));
    // Full resolution: bilinear (align_corners = False) upsampling of scale·flow and of log b.
    const Index gh = from.fmap.dimension(1);
    const Index gw = from.fmap.dimension(2);
    if (taps_x_.size() != static_cast<std::size_t>(from.width) || taps_y_.size() != static_cast<std::size_t>(from.height)) {
      taps_x_ = detail::upsample_taps(gw, cfg_.scale());
      taps_y_ = detail::upsample_taps(gh, cfg_.scale());
    }
    out.resize(from.width, from.height);
    out.iterations = iterations_;
    const std::size_t plane = out.plane();
    const auto s = static_cast<float>(cfg_.scale());
    for (Index c = 0; c < 2; ++c) {
      detail::upsample_plane(flow_grid_.data() + c * gh * gw, gh, gw, taps_x_, taps_y_, s, upsample_rows_,
                             out.flow.data() + c * plane);
      detail::upsample_plane(log_b_grid_.data() + c * gh * gw, gh, gw, taps_x_, taps_y_, 1.0f, upsample_rows_,
                             out.confidence.data() + c * plane);
    }
    Eigen::Map<Eigen::ArrayXf> c(out.confidence.data(), static_cast<Index>(2 * plane));
    c = (c.max(kLogBMin).min(kLogBMax).exp() * (-1.0f / kB0)).exp();
  }

  /// Grid outputs of the last `estimate`: flow in cells (2, h, w), log b (2, h, w), the hidden state.
  [[nodiscard]] const Tensor3<float>& grid_flow() const noexcept { return flow_grid_; }
  [[nodiscard]] const Tensor3<float>& grid_log_b() const noexcept { return log_b_grid_; }
  [[nodiscard]] ConstTensorView3<float> hidden() const {
    return ConstTensorView3<float>(hx_.data(), cfg_.hidden_dim, hx_.dimension(1), hx_.dimension(2));
  }
  /// Mean revision ‖Δ‖ (full-resolution px) of each iteration of the last `estimate`.
  [[nodiscard]] const std::vector<double>& revisions() const noexcept { return revisions_; }
  [[nodiscard]] int iterations() const noexcept { return iterations_; }
  /// The correlation pyramid of the last `estimate`.
  [[nodiscard]] const CorrPyramid<float>& pyramid() const noexcept { return pyramid_; }
  /// Heap allocations made by the workspace so far (constant over a warmed-up loop).
  [[nodiscard]] std::size_t workspace_allocations() const noexcept { return ws_.allocations(); }

  /// FLOPs (2 × multiply–adds of the convolutions and the correlation GEMM) for a W × H frame pair: one encoder
  /// pass (the other frame's features cached) or two (`cold`), the volume, and `iterations` update iterations.
  [[nodiscard]] double flops(int width, int height, int iterations, bool cold = false) const {
    const Index h0 = height / cfg_.downsample;
    const Index w0 = width / cfg_.downsample;
    double enc = 0.0;
    Index h = h0;
    Index w = w0;
    for (const Conv2d<float>* c : {&e1_, &e2_, &e3_}) {
      enc += c->flops(h, w);
      const auto o = c->output_size(h, w);
      h = o[0];
      w = o[1];
    }
    enc += e4_.flops(h, w) + chead_.flops(h, w) + (matcher_ ? matcher_->flops(h0, w0) : fhead_.flops(h, w));
    const double n = static_cast<double>(h * w);
    const double corr = 2.0 * n * n * static_cast<double>(matcher_ ? matcher_->output_dim() : cfg_.feat_dim);
    const double per_pair = zr_ctx_.flops(h, w) + q_dw_ctx_.flops(h, w) + q_pw_ctx_.flops(h, w);
    const double it = menc_corr_.flops(h, w) + menc_flow_.flops(h, w) + menc_out_.flops(h, w) + zr_hm_.flops(h, w) +
                      q_dw_h_.flops(h, w) + q_dw_m_.flops(h, w) + q_pw_hm_.flops(h, w) + head1_.flops(h, w) +
                      head2_.flops(h, w);
    return (cold ? 2.0 : 1.0) * enc + corr + per_pair + static_cast<double>(iterations) * it;
  }

 private:
  static FlowGRUConfig parse_config(const SafeTensors& file) {
    FlowGRUConfig cfg;
    for (const auto& [k, v] : file.metadata()) {
      if (k != "config") continue;
      detail::JsonValue j;
      try {
        j = detail::JsonParser(v).parse_document();
      } catch (const detail::JsonError& e) {
        throw Error(file.source() + ": __metadata__ 'config' is not valid JSON (" + e.message + ")");
      }
      if (j.kind != detail::JsonValue::Kind::kObject) throw Error(file.source() + ": __metadata__ 'config' is not an object");
      const auto integer = [&](const char* key, auto& dst) {
        const detail::JsonValue* x = j.find(key);
        if (x == nullptr) return;
        if (x->kind != detail::JsonValue::Kind::kNumber || !x->is_integer || x->integer < 1)
          throw Error(file.source() + ": config '" + key + "' must be a positive integer");
        dst = static_cast<std::remove_reference_t<decltype(dst)>>(x->integer);
      };
      integer("feat_dim", cfg.feat_dim);
      integer("hidden_dim", cfg.hidden_dim);
      integer("context_dim", cfg.context_dim);
      integer("corr_enc", cfg.corr_enc);
      integer("flow_enc", cfg.flow_enc);
      integer("motion_dim", cfg.motion_dim);
      integer("head_dim", cfg.head_dim);
      integer("levels", cfg.levels);
      integer("radius", cfg.radius);
      integer("downsample", cfg.downsample);
      if (const detail::JsonValue* nm = j.find("name"); nm != nullptr && nm->kind == detail::JsonValue::Kind::kString)
        cfg.name = nm->string;
      if (const detail::JsonValue* mt = j.find("matcher"); mt != nullptr) {
        if (mt->kind != detail::JsonValue::Kind::kString || (mt->string != "own" && mt->string != "droid_fnet"))
          throw Error(file.source() + ": config 'matcher' must be \"own\" or \"droid_fnet\"");
        cfg.matcher = mt->string;
      }
      if (const detail::JsonValue* wd = j.find("widths"); wd != nullptr) {
        if (wd->kind != detail::JsonValue::Kind::kArray || wd->array.size() != 3)
          throw Error(file.source() + ": config 'widths' must be an array of 3 integers");
        for (std::size_t i = 0; i < 3; ++i) {
          if (!wd->array[i].is_integer || wd->array[i].integer < 1)
            throw Error(file.source() + ": config 'widths' must be an array of 3 positive integers");
          cfg.widths[i] = static_cast<Index>(wd->array[i].integer);
        }
      }
    }
    if (cfg.motion_dim < 3) throw Error(file.source() + ": config motion_dim must be ≥ 3 (it includes the 2 flow channels)");
    return cfg;
  }

  void load(const SafeTensors& f) {
    for (const auto& [k, v] : f.metadata())
      if (k == "step") step_ = std::strtol(v.c_str(), nullptr, 10);
    const auto& c = cfg_;
    const auto [w1, w2, w3] = c.widths;
    const Conv2dOptions s2r{.stride = 2, .padding = 1, .activation = Activation::kRelu};
    const Conv2dOptions same3{.stride = 1, .padding = 1};
    const Conv2dOptions pw{};
    e1_ = Conv2d<float>::load(f, "encoder.e1", {w1, 1, 3, 3}, s2r);
    e2_ = Conv2d<float>::load(f, "encoder.e2", {w2, w1, 3, 3}, s2r);
    e3_ = Conv2d<float>::load(f, "encoder.e3", {w3, w2, 3, 3}, s2r);
    e4_ = Conv2d<float>::load(f, "encoder.e4", {w3, w3, 3, 3}, same3);
    fhead_ = Conv2d<float>::load(f, "encoder.fhead", {c.feat_dim, w3, 1, 1}, pw);
    chead_ = Conv2d<float>::load(f, "encoder.chead", {c.hidden_dim + c.context_dim, w3, 1, 1}, pw);
    const Index hx = c.hidden_dim + c.context_dim + c.motion_dim;
    Conv2dOptions relu{.activation = Activation::kRelu};
    {  // the lookup is read pixel-major and dy-major (CorrPyramid::lookup_rows): permute the input channels to match
      const Conv2d<float> m = Conv2d<float>::load(f, "update.menc_corr", {c.corr_enc, c.corr_channels(), 1, 1}, relu);
      const Index side = 2 * c.radius + 1;
      const Index win = side * side;
      Tensor4<float> w(c.corr_enc, c.corr_channels(), 1, 1);
      for (Index o = 0; o < c.corr_enc; ++o)
        for (Index l = 0; l < c.levels; ++l)
          for (Index i = 0; i < side; ++i)    // dx + r
            for (Index j = 0; j < side; ++j)  // dy + r
              w(o, l * win + j * side + i, 0, 0) = m.weight()(o, l * win + i * side + j, 0, 0);
      menc_corr_ = Conv2d<float>(std::move(w), m.bias(), relu);
    }
    menc_flow_ = Conv2d<float>::load(f, "update.menc_flow", {c.flow_enc, 2, 3, 3},
                                     Conv2dOptions{.stride = 1, .padding = 1, .activation = Activation::kRelu});
    menc_out_ = Conv2d<float>::load(f, "update.menc_out", {c.motion_dim - 2, c.corr_enc + c.flow_enc, 1, 1}, relu);
    // The GRU's input [h, context, motion] (flowgru.py's channel order): the context is constant over a pair's
    // iterations, so what it contributes to z, r and q is computed once per pair (`zr_ctx_`, `q_dw_ctx_`,
    // `q_pw_ctx_`, with the biases) and each iteration multiplies only the h and motion channels.
    const Index hd = c.hidden_dim;
    const Index cd = c.context_dim;
    const std::pair<Index, Index> h_cols{0, hd}, ctx_cols{hd, hd + cd}, motion_cols{hd + cd, hx};
    const Conv2d<float> z = Conv2d<float>::load(f, "update.gru_z", {hd, hx, 1, 1}, pw);
    const Conv2d<float> r = Conv2d<float>::load(f, "update.gru_r", {hd, hx, 1, 1}, pw);
    Conv2d<float> zr;
    {  // z and r stacked into one GEMM
      Tensor4<float> w(2 * hd, hx, 1, 1);
      Tensor1<float> b(2 * hd);
      const Index per = hd * hx;
      std::copy(z.weight().data(), z.weight().data() + per, w.data());
      std::copy(r.weight().data(), r.weight().data() + per, w.data() + per);
      std::copy(z.bias().data(), z.bias().data() + hd, b.data());
      std::copy(r.bias().data(), r.bias().data() + hd, b.data() + hd);
      zr = Conv2d<float>(std::move(w), std::move(b), pw);
    }
    zr_hm_ = pointwise_columns(zr, {h_cols, motion_cols}, false, Activation::kSigmoid);
    zr_ctx_ = pointwise_columns(zr, {ctx_cols}, true, Activation::kNone);
    const Conv2d<float> q_dw = Conv2d<float>::load(f, "update.gru_q_dw", {hx, 1, 3, 3},
                                                   Conv2dOptions{.stride = 1, .padding = 1, .groups = static_cast<int>(hx)});
    q_dw_h_ = depthwise_channels(q_dw, h_cols);
    q_dw_m_ = depthwise_channels(q_dw, motion_cols);
    q_dw_ctx_ = depthwise_channels(q_dw, ctx_cols);
    const Conv2d<float> q_pw = Conv2d<float>::load(f, "update.gru_q_pw", {hd, hx, 1, 1}, pw);
    q_pw_hm_ = pointwise_columns(q_pw, {h_cols, motion_cols}, false, Activation::kTanh);
    q_pw_ctx_ = pointwise_columns(q_pw, {ctx_cols}, true, Activation::kNone);
    head1_ = Conv2d<float>::load(f, "update.head1", {c.head_dim, c.hidden_dim, 1, 1}, relu);
    head2_ = Conv2d<float>::load(f, "update.head2", {4, c.head_dim, 3, 3}, same3);
  }

  /// The input-channel ranges `cols` of a 1×1 convolution, in that order, as a convolution of their own (with the
  /// bias when `with_bias`).
  static Conv2d<float> pointwise_columns(const Conv2d<float>& conv, std::initializer_list<std::pair<Index, Index>> cols,
                                         bool with_bias, Activation activation) {
    Index k = 0;
    for (const auto& [c0, c1] : cols) k += c1 - c0;
    const Index o = conv.out_channels();
    Tensor4<float> w(o, k, 1, 1);
    for (Index oc = 0; oc < o; ++oc) {
      Index dst = 0;
      for (const auto& [c0, c1] : cols)
        for (Index ic = c0; ic < c1; ++ic) w(oc, dst++, 0, 0) = conv.weight()(oc, ic, 0, 0);
    }
    Tensor1<float> b;
    if (with_bias) b = conv.bias();
    return Conv2d<float>(std::move(w), std::move(b), Conv2dOptions{.activation = activation});
  }
  /// The channels [c0, c1) of a depthwise convolution, with their biases.
  static Conv2d<float> depthwise_channels(const Conv2d<float>& conv, std::pair<Index, Index> channels) {
    const auto [c0, c1] = channels;
    const Index kk = conv.kernel_h() * conv.kernel_w();
    Tensor4<float> w(c1 - c0, 1, conv.kernel_h(), conv.kernel_w());
    Tensor1<float> b(c1 - c0);
    std::copy(conv.weight().data() + c0 * kk, conv.weight().data() + c1 * kk, w.data());
    std::copy(conv.bias().data() + c0, conv.bias().data() + c1, b.data());
    Conv2dOptions o = conv.options();
    o.groups = static_cast<int>(c1 - c0);
    return Conv2d<float>(std::move(w), std::move(b), o);
  }

  /// With a prior: the prior's grid flow of the pair, upsampled to this grid in this grid's cells (2, h, w); else null.
  const float* prior_flow(const FrameFeatures& from, const FrameFeatures& to) {
    if (!prior_) return nullptr;
    if (!from.prior || !to.prior)
      throw Error("FlowGRUNet::estimate: features prepared without this network's prior");
    prior_->run_grid(*from.prior, *to.prior, prior_->prior_flow(*from.prior, *to.prior));
    const Tensor3<float>& coarse = prior_->flow_grid_;
    const Index ratio = prior_->cfg_.scale() / cfg_.scale();
    const Index ch = coarse.dimension(1);
    const Index cw = coarse.dimension(2);
    if (prior_taps_x_.size() != static_cast<std::size_t>(cw * ratio) ||
        prior_taps_y_.size() != static_cast<std::size_t>(ch * ratio)) {
      prior_taps_x_ = detail::upsample_taps(cw, static_cast<int>(ratio));
      prior_taps_y_ = detail::upsample_taps(ch, static_cast<int>(ratio));
    }
    if (ch * ratio != from.fmap.dimension(1) || cw * ratio != from.fmap.dimension(2))
      throw Error("FlowGRUNet: the prior's grid does not cover this network's " +
                  std::to_string(from.fmap.dimension(2)) + "×" + std::to_string(from.fmap.dimension(1)) + " grid");
    ensure_shape(prior_grid_, 2, ch * ratio, cw * ratio);
    for (Index c = 0; c < 2; ++c)
      detail::upsample_plane(coarse.data() + c * ch * cw, ch, cw, prior_taps_x_, prior_taps_y_,
                             static_cast<float>(ratio), upsample_rows_, prior_grid_.data() + c * ch * cw * ratio * ratio);
    return prior_grid_.data();
  }

  /// The iterations on the grid from `prior` (2, h, w) in cells (shape checked by prior_flow), or from the null flow:
  /// fills flow_grid_ (cells), log_b_grid_, iterations_, revisions_.
  void run_grid(const FrameFeatures& from, const FrameFeatures& to, const float* prior) {
    const auto& c = cfg_;
    const Index gh = from.fmap.dimension(1);
    const Index gw = from.fmap.dimension(2);
    const Index n = gh * gw;
    pyramid_.build(cview(from.fmap), cview(to.fmap), c.levels, std::sqrt(static_cast<double>(c.feat_dim)), ws_);
    const Index hd = c.hidden_dim;
    const Index hm = c.hidden_dim + c.motion_dim;  // hx_ = [h, motion]; motion's last 2 channels are the raw flow
    ensure_shape(hx_, hm, gh, gw);
    ensure_shape(rh_, hd, gh, gw);
    ensure_shape(dq_, hm, gh, gw);
    ensure_shape(dq_ctx_, c.context_dim, gh, gw);
    ensure_shape(cf_, c.corr_enc + c.flow_enc, gh, gw);
    ensure_shape(zr_, 2 * hd, gh, gw);
    ensure_shape(zr_ctx_map_, 2 * hd, gh, gw);
    ensure_shape(q_, hd, gh, gw);
    ensure_shape(q_ctx_map_, hd, gh, gw);
    ensure_shape(h1_, c.head_dim, gh, gw);
    ensure_shape(out4_, 4, gh, gw);
    ensure_shape(coords1_, 2, gh, gw);
    ensure_shape(flow_grid_, 2, gh, gw);
    ensure_shape(log_b_grid_, 2, gh, gw);
    // The context's share of z, r and q (biases included), once per pair.
    zr_ctx_.forward_raw(from.context.data(), gh, gw, zr_ctx_map_.data(), ws_);
    q_dw_ctx_.forward_raw(from.context.data(), gh, gw, dq_ctx_.data(), ws_);
    q_pw_ctx_.forward_raw(dq_ctx_.data(), gh, gw, q_ctx_map_.data(), ws_);
    float* hx = hx_.data();
    float* motion = hx + hd * n;
    std::copy(from.hidden0.data(), from.hidden0.data() + hd * n, hx);
    float* flow = hx + (hm - 2) * n;
    if (prior != nullptr) {
      std::copy(prior, prior + 2 * n, flow);
    } else {
      std::fill(flow, flow + 2 * n, 0.0f);
    }
    for (Index y = 0; y < gh; ++y)
      for (Index x = 0; x < gw; ++x) {
        coords1_(0, y, x) = static_cast<float>(x) + flow[y * gw + x];
        coords1_(1, y, x) = static_cast<float>(y) + flow[n + y * gw + x];
      }
    using Arr = Eigen::Array<float, Eigen::Dynamic, 1>;
    revisions_.clear();
    iterations_ = 0;
    const double scale = static_cast<double>(c.scale());
    for (int it = 0; it < options_.max_iterations; ++it) {
      pyramid_.lookup_rows(cview(coords1_), c.radius, corr_rows_, ws_.pool(), CorrLookupAlignment::kPixelCentre);
      menc_corr_.forward_pixel_major(corr_rows_.data(), n, cf_.data(), ws_);
      menc_flow_.forward_raw(flow, gh, gw, cf_.data() + c.corr_enc * n, ws_);
      menc_out_.forward_raw(cf_.data(), gh, gw, motion, ws_);
      // z, r = σ(context share + W_zr · [h, motion]); q = tanh(context share + W_q · dw([r ⊙ h, motion]))
      std::copy(zr_ctx_map_.data(), zr_ctx_map_.data() + 2 * hd * n, zr_.data());
      zr_hm_.forward_accumulate_raw(hx, n, zr_.data(), ws_);
      Eigen::Map<Arr> h(hx, hd * n);
      Eigen::Map<const Arr> z(zr_.data(), hd * n);
      Eigen::Map<const Arr> r(zr_.data() + hd * n, hd * n);
      Eigen::Map<Arr>(rh_.data(), hd * n) = r * h;
      q_dw_h_.forward_raw(rh_.data(), gh, gw, dq_.data(), ws_);
      q_dw_m_.forward_raw(motion, gh, gw, dq_.data() + hd * n, ws_);
      std::copy(q_ctx_map_.data(), q_ctx_map_.data() + hd * n, q_.data());
      q_pw_hm_.forward_accumulate_raw(dq_.data(), n, q_.data(), ws_);
      h = (1.0f - z) * h + z * Eigen::Map<const Arr>(q_.data(), hd * n);
      head1_.forward_raw(hx, gh, gw, h1_.data(), ws_);
      head2_.forward_raw(h1_.data(), gh, gw, out4_.data(), ws_);
      const float* delta = out4_.data();
      double sum = 0.0;
      for (Index p = 0; p < n; ++p) {
        const float dx = delta[p];
        const float dy = delta[n + p];
        sum += std::sqrt(static_cast<double>(dx) * dx + static_cast<double>(dy) * dy);
        coords1_.data()[p] += dx;
        coords1_.data()[n + p] += dy;
      }
      for (Index y = 0; y < gh; ++y)
        for (Index x = 0; x < gw; ++x) {
          const Index p = y * gw + x;
          flow[p] = coords1_.data()[p] - static_cast<float>(x);
          flow[n + p] = coords1_.data()[n + p] - static_cast<float>(y);
        }
      const double revision = sum / static_cast<double>(n) * scale;
      revisions_.push_back(revision);
      iterations_ = it + 1;
      if (options_.stop_rule && revision < options_.stop_px) break;
    }
    std::copy(flow, flow + 2 * n, flow_grid_.data());
    std::copy(out4_.data() + 2 * n, out4_.data() + 4 * n, log_b_grid_.data());
  }

  FlowGRUConfig cfg_;
  FlowGRUOptions options_;
  Workspace<float> ws_{nullptr};
  long step_ = -1;
  Conv2d<float> e1_, e2_, e3_, e4_, fhead_, chead_;  // fhead_ unused with DROID's matcher
  std::optional<BasicEncoder<float>> matcher_;       // DROID's fnet (config matcher "droid_fnet")
  Conv2d<float> menc_corr_, menc_flow_, menc_out_, head1_, head2_;
  Conv2d<float> zr_hm_, zr_ctx_, q_dw_h_, q_dw_m_, q_dw_ctx_, q_pw_hm_, q_pw_ctx_;  // the GRU, split (see load)
  // encoder buffers
  Tensor3<float> input_, t1_, t2_, t3_, t4_, tc_, droid_input_;
  std::vector<float> norm_;
  // pair buffers
  CorrPyramid<float> pyramid_;
  Tensor2<float> corr_rows_;  // (cells, levels · (2r+1)²), CorrPyramid::lookup_rows
  Tensor3<float> hx_, rh_, dq_, dq_ctx_, cf_, zr_, zr_ctx_map_, q_, q_ctx_map_, h1_, out4_, coords1_, flow_grid_,
      log_b_grid_;
  std::vector<detail::UpsampleTap> taps_x_, taps_y_;
  std::vector<float> upsample_rows_;
  std::vector<double> revisions_;
  int iterations_ = 0;
  std::unique_ptr<FlowGRUNet> prior_;  // optional coarse network whose flow seeds the GRU (set_prior)
  std::vector<detail::UpsampleTap> prior_taps_x_, prior_taps_y_;
  Tensor3<float> prior_grid_;  // the prior's flow on this grid, in this grid's cells
};

static_assert(FlowEstimator<FlowGRUNet>);

/// The network of `weights`, seeded by the network of `prior_weights` when that path is not empty (a cascade, e.g.
/// FlowGRU-S before the fine grid: see FlowGRUNet's class comment). Both use `options`.
[[nodiscard]] inline std::unique_ptr<FlowGRUNet> make_flow_gru(const std::filesystem::path& weights,
                                                               const std::filesystem::path& prior_weights = {},
                                                               const FlowGRUOptions& options = {}) {
  auto net = std::make_unique<FlowGRUNet>(weights, options);
  if (!prior_weights.empty()) net->set_prior(std::make_unique<FlowGRUNet>(prior_weights, options));
  return net;
}

FLOWSLAM_END_NAMESPACE

# SPDX-License-Identifier: BSD-3-Clause
# FlowGRU: flowslam's small learned optical-flow network (PyTorch reference definition; the C++ FlowNet mirrors it).
"""FlowGRU — the single source of truth for the architecture the C++ network re-implements.

Everything the C++ side needs is stated here and repeated in docs/training.md ("Architecture spec").
Layouts: every tensor is NCHW float32 (N = batch, C = channels, H = rows (y, down), W = columns (x, right)).
Coordinates: pixel centres — integer (x, y) is the centre of pixel/cell (x, y); x right, y down. Grid
coordinates are in cells of the 1/8 feature grid; flow on the grid is in cells, at full resolution in pixels.

Pipeline for one frame pair (image1 → image2, forward flow: I1(x) ≈ I2(x + f(x))):
  1. Input: 8-bit grayscale frame (1 channel: the paper runs the network on grayscale; no RGB replication).
     ``prepare_input``: box-average ``downsample``×``downsample`` blocks (2 for S/XS: 640×480 → 320×240;
     1 for the fine-grid variant), then ``x = 2·(g/255) − 1``. Network input size must be a multiple of 8.
  2. Encoder (shared trunk, both frames): e1..e4 → fmap (unit-norm, D ch) and context (tanh hidden h0,
     relu context inp). Grid = input/8 (40×30 at 320×240).
  3. Correlation volume: C[n, i1, j1, i2, j2] = sqrt(D) · <f1(i1,j1), f2(i2,j2)> with unit-norm features
     (i.e. cosine similarity × sqrt(D)). Pyramid: level 0 = C; level l+1 = 2×2 average pooling (stride 2,
     floor, no padding) over the *target* dims (i2, j2) of level l. ``levels`` levels (3 for S).
  4. Lookup at coords1 (N, 2, h, w) [channel 0 = x, 1 = y, grid cells]: for level l the query is
     q = (coords1 + 0.5) / 2^l − 0.5 (pixel-centre mapping of a 2^l-pooled grid), and for offsets
     dx, dy ∈ [−r, r] the value C_l(q + (dx, dy)) is sampled bilinearly; each of the 4 integer taps
     outside the level's grid contributes 0. Output channel = l·(2r+1)² + (dx+r)·(2r+1) + (dy+r)
     (level-major, then x-offset-major, then y-offset).
  5. Iterations (null-flow prior): coords0 = coords1 = cell grid (x = j, y = i); h = h0. Each iteration:
       corr  = lookup(pyramid, coords1)                          (N, L·(2r+1)², h, w)
       flow  = coords1 − coords0                                 (N, 2, h, w), cells
       m     = motion_encoder(corr, flow)                        (N, M, h, w)
       h     = ConvGRU(h, x = cat(inp, m))
       out   = head(h): delta = out[:, 0:2] (cells), log_b = out[:, 2:4]
       coords1 = coords1 + delta
     Training runs a fixed number K of iterations; inference stops when mean over cells of
     ||delta||₂ · scale < 0.5 px (scale = 8·downsample px per cell at full resolution) or after 20.
  6. Output: full-resolution flow = bilinear upsampling of scale·(coords1 − coords0) by ``scale`` =
     8·downsample with PyTorch ``align_corners=False`` semantics (source = (dst + 0.5)/scale − 0.5,
     clamped at 0 and at the last row/column, i.e. edge replicate). log_b is upsampled the same way (no
     value scaling). b = exp(clamp(log_b, LOGB_MIN, LOGB_MAX)) is the per-axis Laplace scale in
     full-resolution pixels (E|e_axis| = b). Confidence c = exp(−b / B0) ∈ (0, 1], B0 = 2 / ln(1/0.3),
     so that the paper's gate c > 0.3 is exactly b < 2 px (expected per-axis error below 2 px).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

LOGB_MIN = -3.0  #: clamp of the Laplace log-scale (b ≥ 0.05 px)
LOGB_MAX = 5.0  #: b ≤ 148 px
B0 = 2.0 / math.log(1.0 / 0.3)  #: c = exp(−b/B0); c = 0.3 ⟺ b = 2 px (1.661 px)
NORM_EPS = 1e-6  #: feature L2 normalisation f / max(||f||, NORM_EPS)
STOP_PX = 0.5  #: inference stop rule: mean ||delta|| below 0.5 px at full resolution
MAX_ITERS = 20  #: inference iteration cap (paper §III)


@dataclass
class FlowGRUConfig:
    name: str = "flowgru_s"
    widths: tuple = (16, 16, 32)  #: e1, e2, e3/e4 channels
    feat_dim: int = 32  #: D, matching feature channels
    hidden_dim: int = 32  #: ConvGRU hidden state channels
    context_dim: int = 16  #: context ("inp") channels
    corr_enc: int = 32  #: motion encoder: corr 1×1 → corr_enc
    flow_enc: int = 16  #: motion encoder: flow 3×3 → flow_enc
    motion_dim: int = 32  #: motion features incl. the 2 raw flow channels
    head_dim: int = 32
    levels: int = 3
    radius: int = 3
    downsample: int = 2  #: box downsampling of the full-resolution frame before the network
    #: matching features: "own" = the encoder's fhead; "droid_fnet" = DROID-SLAM's frozen feature encoder (droid_fnet.py),
    #: L2-normalised like ours; its weights are read at run time from DROID's file, never stored with ours
    matcher: str = "own"

    @property
    def scale(self) -> int:
        """Full-resolution pixels per grid cell."""
        return 8 * self.downsample

    @property
    def corr_channels(self) -> int:
        return self.levels * (2 * self.radius + 1) ** 2

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


CONFIGS = {
    # flow-network.md §3 FlowGRU-S (1-channel input: 36,306 params); 640×480 → 320×240 → 40×30 grid.
    "s": FlowGRUConfig(),
    # §3 XS fallback: widths 12/16/24, 24-d features, h = 24.
    "xs": FlowGRUConfig(name="flowgru_xs", widths=(12, 16, 24), feat_dim=24, hidden_dim=24, context_dim=12,
                        corr_enc=24, flow_enc=12, motion_dim=24, head_dim=24),
    # S widths on the paper's finer 80×60 grid (no input downsampling, 8 px per cell); a 4th pyramid level keeps
    # the lookup's reach in pixels (radius 3 at level 3 = 24 cells = 192 px, as S's level 2 = 12 cells of 16 px).
    "s_fine": FlowGRUConfig(name="flowgru_s_fine", downsample=1, levels=4),
    # s_fine whose correlation is built from DROID's 128-d fnet features (frozen, trained on TartanAir) instead of
    # its own 32-d ones; the context/hidden state stays ours. Correlation scale sqrt(feat_dim = 32) as in s_fine.
    "s_fine_droid": FlowGRUConfig(name="flowgru_s_fine_droid", downsample=1, levels=4, matcher="droid_fnet"),
    # S with DROID's features (on S's 320×240 input: a 40×30 grid of 128-d features); measured, not shipped
    # (models/flow_droid/MODEL_CARD.md).
    "s_droid": FlowGRUConfig(name="flowgru_s_droid", matcher="droid_fnet"),
}


class Encoder(nn.Module):
    """Shared trunk: e1..e3 are 3×3 stride-2 convs (pad 1) + ReLU, e4 a 3×3 residual conv, two 1×1 heads."""

    def __init__(self, cfg: FlowGRUConfig):
        super().__init__()
        w1, w2, w3 = cfg.widths
        self.e1 = nn.Conv2d(1, w1, 3, stride=2, padding=1)
        self.e2 = nn.Conv2d(w1, w2, 3, stride=2, padding=1)
        self.e3 = nn.Conv2d(w2, w3, 3, stride=2, padding=1)
        self.e4 = nn.Conv2d(w3, w3, 3, stride=1, padding=1)
        self.fhead = nn.Conv2d(w3, cfg.feat_dim, 1)
        self.chead = nn.Conv2d(w3, cfg.hidden_dim + cfg.context_dim, 1)
        self.hidden_dim = cfg.hidden_dim

    def forward(self, x):
        """x (N,1,H,W) → fmap (N,D,H/8,W/8) unit-norm, h0 (N,hidden,..) = tanh, inp (N,context,..) = relu."""
        y = F.relu(self.e1(x))
        y = F.relu(self.e2(y))
        y = F.relu(self.e3(y))
        y = F.relu(y + self.e4(y))
        f = self.fhead(y)
        f = f / f.norm(dim=1, keepdim=True).clamp_min(NORM_EPS)
        c = self.chead(y)
        return f, torch.tanh(c[:, :self.hidden_dim]), F.relu(c[:, self.hidden_dim:])


class UpdateBlock(nn.Module):
    """Motion encoder + ConvGRU (1×1 gates, depthwise-separable candidate) + delta/log-b head."""

    def __init__(self, cfg: FlowGRUConfig):
        super().__init__()
        cc = cfg.corr_channels
        self.menc_corr = nn.Conv2d(cc, cfg.corr_enc, 1)
        self.menc_flow = nn.Conv2d(2, cfg.flow_enc, 3, padding=1)
        self.menc_out = nn.Conv2d(cfg.corr_enc + cfg.flow_enc, cfg.motion_dim - 2, 1)
        hx = cfg.hidden_dim + cfg.context_dim + cfg.motion_dim
        self.gru_z = nn.Conv2d(hx, cfg.hidden_dim, 1)
        self.gru_r = nn.Conv2d(hx, cfg.hidden_dim, 1)
        self.gru_q_dw = nn.Conv2d(hx, hx, 3, padding=1, groups=hx)
        self.gru_q_pw = nn.Conv2d(hx, cfg.hidden_dim, 1)
        self.head1 = nn.Conv2d(cfg.hidden_dim, cfg.head_dim, 1)
        self.head2 = nn.Conv2d(cfg.head_dim, 4, 3, padding=1)

    def forward(self, h, inp, corr, flow):
        """h (N,hid,h,w), inp (N,ctx,..), corr (N,L(2r+1)²,..), flow (N,2,..) cells → h', delta (N,2), log_b (N,2)."""
        c = F.relu(self.menc_corr(corr))
        fl = F.relu(self.menc_flow(flow))
        m = torch.cat([F.relu(self.menc_out(torch.cat([c, fl], 1))), flow], 1)
        x = torch.cat([inp, m], 1)
        hx = torch.cat([h, x], 1)
        z = torch.sigmoid(self.gru_z(hx))
        r = torch.sigmoid(self.gru_r(hx))
        q = torch.tanh(self.gru_q_pw(self.gru_q_dw(torch.cat([r * h, x], 1))))
        h = (1 - z) * h + z * q
        out = self.head2(F.relu(self.head1(h)))
        return h, out[:, 0:2], out[:, 2:4]


def coords_grid(n: int, h: int, w: int, device=None):
    """(N,2,h,w): channel 0 = x = column index, channel 1 = y = row index (cell centres)."""
    ys, xs = torch.meshgrid(torch.arange(h, dtype=torch.float32, device=device),
                            torch.arange(w, dtype=torch.float32, device=device), indexing="ij")
    return torch.stack([xs, ys], 0)[None].expand(n, 2, h, w).contiguous()


def corr_volume(f1, f2, scale: float):
    """(N,D,h,w)×(N,D,h2,w2) → (N·h·w, 1, h2, w2) = scale·f1ᵀf2 (row = source cell i1·w + j1)."""
    n, d, h, w = f1.shape
    h2, w2 = f2.shape[2:]
    c = torch.matmul(f1.reshape(n, d, h * w).transpose(1, 2), f2.reshape(n, d, h2 * w2))
    return (c * scale).reshape(n * h * w, 1, h2, w2)


def corr_pyramid(f1, f2, levels: int, scale: float):
    pyr = [corr_volume(f1, f2, scale)]
    for _ in range(levels - 1):
        pyr.append(F.avg_pool2d(pyr[-1], 2, stride=2))
    return pyr


def corr_lookup(pyr, coords1, radius: int, sinks: list | None = None):
    """Bilinear radius-r lookup (zero outside) → (N, L·(2r+1)², h, w), channels level/x-offset/y-offset-major.
    With `sinks` (one dict per level, shared by all lookups of a training step) each level is sampled by
    _WindowLookup instead of grid_sample: the same values, a much cheaper backward, no gradient to coords1."""
    n, _, h, w = coords1.shape
    k = 2 * radius + 1
    d = torch.arange(-radius, radius + 1, dtype=coords1.dtype, device=coords1.device)
    # grid (k, k, 2) indexed [a = dx index, b = dy index] so that the flattened output index is a·k + b.
    dx = d.view(k, 1).expand(k, k)
    dy = d.view(1, k).expand(k, k)
    c = coords1.permute(0, 2, 3, 1).reshape(n * h * w, 1, 1, 2)
    out = []
    for lvl, vol in enumerate(pyr):
        h2, w2 = vol.shape[2:]
        q = (c + 0.5) / (2 ** lvl) - 0.5
        if sinks is not None:
            out.append(_WindowLookup.apply(vol, q.reshape(-1, 2), radius, sinks[lvl]).reshape(n, h, w, k * k))
            continue
        x = q[..., 0] + dx  # (B, k, k)
        y = q[..., 1] + dy
        # align_corners=False: unnormalised = ((g + 1)·size − 1)/2 = pixel index exactly, for any size ≥ 1.
        g = torch.stack([(2 * x + 1) / w2 - 1, (2 * y + 1) / h2 - 1], -1)
        s = F.grid_sample(vol, g, mode="bilinear", padding_mode="zeros", align_corners=False)
        out.append(s.reshape(n, h, w, k * k))
    return torch.cat(out, -1).permute(0, 3, 1, 2).contiguous()


class _WindowLookup(torch.autograd.Function):
    """One pyramid level of `corr_lookup(..., sinks)` for training: grid_sample's values (to float rounding), a much
    cheaper backward.

    grid_sample's backward allocates and zero-fills a volume-sized gradient for each of the K·L lookups of a
    training step, and autograd then adds those K gradients per level: at the fine grid (a 1728² volume per pair at
    384×288) that fill + add was 60 % of a step. Here the (2r+2)² integer taps around the query are gathered once
    and interpolated separably (x, then y; the offsets are integers, so all (2r+1)² samples share the fractional
    weights), and every iteration's backward scatter-adds into one gradient buffer per level (`sink`). The buffer is
    handed to autograd by the last of the step's lookups to run its backward (in the model the first iteration's,
    on which every later one depends); the others return no gradient for the volume. Every lookup of a step must
    reach the loss. Coordinates get no gradient (the model detaches them).
    """

    @staticmethod
    def forward(ctx, vol, q, radius: int, sink: dict):
        b, _, h2, w2 = vol.shape
        p = 2 * radius + 2
        base = torch.floor(q)
        frac = q - base
        t = torch.arange(p, device=q.device)
        xs = base[:, 0:1].long() - radius + t  # (B, P)
        ys = base[:, 1:2].long() - radius + t
        ok = ((ys >= 0) & (ys < h2))[:, :, None] & ((xs >= 0) & (xs < w2))[:, None, :]  # (B, P_y, P_x)
        idx = (ys.clamp(0, h2 - 1) * w2)[:, :, None] + xs.clamp(0, w2 - 1)[:, None, :]
        taps = torch.gather(vol.reshape(b, h2 * w2), 1, idx.reshape(b, p * p)).reshape(b, p, p) * ok
        ax = frac[:, 0].view(b, 1, 1)
        ay = frac[:, 1].view(b, 1, 1)
        rows = (1 - ax) * taps[:, :, :-1] + ax * taps[:, :, 1:]  # (B, P_y, side_x)
        out = (1 - ay) * rows[:, :-1, :] + ay * rows[:, 1:, :]  # (B, side_y, side_x)
        ctx.save_for_backward(idx, ok, frac)
        ctx.shape, ctx.sink = vol.shape, sink
        sink["lookups"] = sink.get("lookups", 0) + 1
        return out.transpose(1, 2).reshape(b, -1)  # x-offset-major, then y

    @staticmethod
    def backward(ctx, grad):
        idx, ok, frac = ctx.saved_tensors
        b, _, h2, w2 = ctx.shape
        side = idx.shape[1] - 1
        g = grad.reshape(b, side, side).transpose(1, 2)  # (B, side_y, side_x)
        ax = frac[:, 0].view(b, 1, 1)
        ay = frac[:, 1].view(b, 1, 1)
        g_rows = F.pad((1 - ay) * g, (0, 0, 0, 1)) + F.pad(ay * g, (0, 0, 1, 0))  # (B, P_y, side_x)
        g_taps = (F.pad((1 - ax) * g_rows, (0, 1)) + F.pad(ax * g_rows, (1, 0))) * ok  # (B, P_y, P_x)
        if "grad" not in ctx.sink:
            ctx.sink["grad"] = torch.zeros(b, h2 * w2, dtype=grad.dtype, device=grad.device)
        acc = ctx.sink["grad"]
        acc.scatter_add_(1, idx.reshape(b, -1), g_taps.reshape(b, -1))
        ctx.sink["backwards"] = ctx.sink.get("backwards", 0) + 1
        if ctx.sink["backwards"] < ctx.sink["lookups"]:
            return None, None, None, None
        return acc.view(ctx.shape), None, None, None


def upsample(x, factor: int):
    """Bilinear upsampling by an integer factor, align_corners=False (edge-clamped); no value scaling."""
    return F.interpolate(x, scale_factor=factor, mode="bilinear", align_corners=False)


def confidence_from_logb(log_b):
    """c = exp(−b/B0) with b = exp(clamp(log_b)) in full-resolution pixels."""
    return torch.exp(-torch.exp(log_b.clamp(LOGB_MIN, LOGB_MAX)) / B0)


def prepare_input(gray_u8, downsample: int):
    """gray (N,1,H,W) uint8 or float in [0,255] → box-averaged by `downsample`, scaled to 2·(g/255) − 1."""
    g = gray_u8.float() / 255.0
    if downsample > 1:
        g = F.avg_pool2d(g, downsample, stride=downsample)
    return 2.0 * g - 1.0


class FlowGRU(nn.Module):
    def __init__(self, cfg: FlowGRUConfig = CONFIGS["s"], matcher: nn.Module | None = None):
        """`matcher`: the frozen DroidFnet that cfg.matcher == "droid_fnet" needs (droid_fnet.load_droid_fnet)."""
        super().__init__()
        self.cfg = cfg
        self.encoder = Encoder(cfg)
        self.update = UpdateBlock(cfg)
        self.fast_lookup = True  #: training steps use corr_lookup's _WindowLookup path (same values, cheaper backward)
        if (cfg.matcher == "droid_fnet") != (matcher is not None):
            raise ValueError(f"{cfg.name}: matcher {cfg.matcher!r} needs a DroidFnet exactly when it is 'droid_fnet'")
        # Not a registered submodule: DROID's weights stay out of state_dict(), the optimiser and our exports.
        object.__setattr__(self, "matcher", matcher)

    def features(self, x):
        """Prepared input → (matching features (N,D,h,w) unit-norm, hidden0, context)."""
        f, h, inp = self.encoder(x)
        if self.matcher is not None:
            with torch.no_grad():
                f = self.matcher(x)
                f = f / f.norm(dim=1, keepdim=True).clamp_min(NORM_EPS)
        return f, h, inp

    def forward(self, x1, x2, iters: int = 6, stop_rule: bool = False, trace: dict | None = None,
                flow_init=None):
        """x1, x2: prepared inputs (N,1,H,W) (see prepare_input). Returns a list with one entry per
        iteration of (flow_grid (N,2,h,w) cells, log_b_grid (N,2,h,w)). With stop_rule, iterates until
        mean ||delta||·scale < STOP_PX or MAX_ITERS (iters ignored). `trace` (a dict) receives
        intermediate tensors for the parity test vector. `flow_init` (N,2,h,w) cells: start the iterations
        there instead of at the null flow (a prior network's flow, see cascade)."""
        cfg = self.cfg
        f1, h, inp = self.features(x1)
        f2, _, _ = self.features(x2)
        pyr = corr_pyramid(f1, f2, cfg.levels, math.sqrt(cfg.feat_dim))
        n, _, gh, gw = f1.shape
        coords0 = coords_grid(n, gh, gw, x1.device)
        coords1 = coords0.clone() if flow_init is None else coords0 + flow_init
        preds = []
        n_iter = MAX_ITERS if stop_rule else iters
        fast = self.fast_lookup and torch.is_grad_enabled() and trace is None
        sinks = [{} for _ in pyr]  # the gradient buffers of this step's lookups (fast path only)
        for it in range(n_iter):
            coords1 = coords1.detach()  # RAFT: no gradient through the sampling positions
            corr = corr_lookup(pyr, coords1, cfg.radius, sinks if fast else None)
            flow = coords1 - coords0
            h, delta, log_b = self.update(h, inp, corr, flow)
            coords1 = coords1 + delta
            preds.append((coords1 - coords0, log_b))
            if trace is not None and it == 0:
                trace.update(fmap1=f1, fmap2=f2, hidden0=self.encoder(x1)[1], context=inp, corr0=pyr[0],
                             lookup_iter0=corr, hidden_iter0=h, delta_iter0=delta, log_b_iter0=log_b)
            if stop_rule and delta.norm(dim=1).mean().item() * cfg.scale < STOP_PX:
                break
        return preds

    def full_resolution(self, flow_grid, log_b_grid):
        """Grid outputs → full-resolution flow (px), log_b and confidence (N,2,8·ds·h, 8·ds·w)."""
        s = self.cfg.scale
        flow = upsample(flow_grid * s, s)
        log_b = upsample(log_b_grid, s)
        return flow, log_b, confidence_from_logb(log_b)


def seed_on_grid(prior_flow_grid, prior_cfg: FlowGRUConfig, cfg: FlowGRUConfig):
    """A prior network's grid flow (N,2,h',w') in its cells → cfg's grid in cfg's cells: bilinear upsampling by the
    cell ratio (align_corners = False), values × the ratio (FlowGRUNet::prior_flow in C++)."""
    ratio = prior_cfg.scale // cfg.scale
    assert ratio >= 1 and prior_cfg.scale % cfg.scale == 0, "the prior's cells must be a multiple of the network's"
    return upsample(prior_flow_grid * ratio, ratio) if ratio > 1 else prior_flow_grid


def cascade(prior: FlowGRU, model: FlowGRU, g1, g2, iters: int = 6, stop_rule: bool = False):
    """The prior network's flow seeds `model` (FlowGRUNet::set_prior in C++): g1, g2 raw gray (N,1,H,W) 0..255;
    the prior runs from the null flow, its last grid flow is bilinearly upsampled to model's grid (values × the
    cell ratio), and model iterates from there. Returns (prior's predictions, model's predictions)."""
    p = prior(prepare_input(g1, prior.cfg.downsample), prepare_input(g2, prior.cfg.downsample), iters=iters,
              stop_rule=stop_rule)
    init = seed_on_grid(p[-1][0], prior.cfg, model.cfg)
    m = model(prepare_input(g1, model.cfg.downsample), prepare_input(g2, model.cfg.downsample), iters=iters,
              stop_rule=stop_rule, flow_init=init)
    return p, m


def count_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())

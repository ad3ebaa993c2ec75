# SPDX-License-Identifier: BSD-3-Clause
# Re-fits only the confidence readout of a FlowGRU export to the association's correctness (the flow stays bit-identical).
"""Retrain a FlowGRU export's confidence as the probability that the flow is right to the association's 2 px.

  /usr/bin/python3 tools/training/train_confidence.py --weights models/flow/flowgru_s.safetensors \
      --render build/tools/flowslam_render/flowslam_render --work-dir /tmp/conf_s --out-dir models/flow_conf

Why: the Laplace NLL (train.py) fits b ≈ E|e| over every pixel, most of them textureless, and OF-U reads
c = exp(−b/B0). On hospital that c ranks the association's right and wrong matches only weakly (AUC 0.64–0.72,
benchmarks/RESULTS.md) and is low at right matches (0.46 for S), so the paper's c > 0.3 map-point gate drops many of
them. Here c is fitted to what OF-U needs it for: per axis, c_a ≈ P(|e_a| < --tau px) (τ = √2 by default, so
c_x·c_y ≈ P(‖e‖ < 2 px), the FlowAssociation radius), by a binary cross-entropy on the same c = exp(−exp(log_b)/B0)
the C++ network computes. Only the two log-b rows of `update.head2` (2·32·3·3 + 2 = 578 numbers) change; every
other tensor, the flow and the stop rule stay bit-identical, so OF's results do not move and the C++ side needs no
change. Warm start: the export's own rows.

Data: --pairs generator pairs (`flowslam_render --training-pairs`, seeds from --seed-base, never the trainers' seeds
≥ 1000 … nor the held-out seed 7) with train.py's augmentation at full strength; the network runs each pair with the
inference stop rule (with --prior: seeded by the prior, as the cascade runs) and the last iteration's head features
relu(head1(h)) are kept with the per-axis error at the network's input resolution. The loss is half the mean over
valid pixels and half the mean over corner pixels (Shi–Tomasi, 5×5 non-maximum suppression, the strongest
--corners per pair: the association's keypoints are corners). Held-out: --heldout pairs of seed --heldout-seed,
unaugmented. Features are cached in --work-dir (features.pt, heldout.pt), so a re-run skips the extraction.
Hospital (the evaluation set) is never read.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import flowgru as fg  # noqa: E402
from export import export, export_cascade_testvector, load_weights  # noqa: E402
from safetensors_io import read_safetensors  # noqa: E402
from train import MAX_FLOW_PX, augment, load_chunk, log, prior_seed, render_pairs  # noqa: E402

CORRECT_PX = 2.0  #: FlowAssociation's radius: a flow within 2 px of the truth finds the right keypoint


def corner_mask(gray, count: int):
    """gray (1,1,h,w) in [0,1] → bool (h,w): the `count` strongest Shi–Tomasi corners (min eigenvalue of the 5×5
    structure tensor of Sobel gradients) after 5×5 non-maximum suppression, 4 px from the border."""
    sx = torch.tensor([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]]).view(1, 1, 3, 3) / 8
    ix = F.conv2d(F.pad(gray, (1, 1, 1, 1), mode="replicate"), sx)
    iy = F.conv2d(F.pad(gray, (1, 1, 1, 1), mode="replicate"), sx.transpose(2, 3))
    box = lambda t: F.avg_pool2d(F.pad(t, (2, 2, 2, 2), mode="replicate"), 5, stride=1)  # noqa: E731
    a, b, c = box(ix * ix), box(ix * iy), box(iy * iy)
    lam = 0.5 * (a + c) - torch.sqrt((0.25 * (a - c) ** 2 + b * b).clamp_min(0))
    peak = (lam == F.max_pool2d(lam, 5, stride=1, padding=2)) & (lam > 1e-6)
    peak[..., :4, :] = peak[..., -4:, :] = False
    peak[..., :, :4] = peak[..., :, -4:] = False
    score = torch.where(peak, lam, torch.zeros_like(lam)).flatten()
    k = min(count, int(peak.sum()))
    m = torch.zeros_like(score, dtype=torch.bool)
    if k > 0:
        m[torch.topk(score, k).indices] = True
    return m.view(gray.shape[2:])


@torch.no_grad()
def extract(model, prior, arrays, rng, aug: bool, corners: int):
    """Runs every pair with the stop rule → list of dicts: feat (32,gh,gw) f16 = relu(head1(h)) of the last
    iteration, err (2,H,W) f16 per-axis |e| in full-resolution px, valid (H,W) bool, corner (H,W) bool, log_b
    (2,gh,gw) f32 (the export's own readout, for the 'before' figures)."""
    cfg = model.cfg
    i1s, i2s, fls, vds, _ = arrays
    captured = {}
    hook = model.update.head1.register_forward_hook(lambda m, i, o: captured.__setitem__("h1", o))
    out = []
    for q in range(i1s.shape[0]):
        i1 = torch.from_numpy(i1s[q:q + 1].astype(np.float32))[:, None] / 255
        i2 = torch.from_numpy(i2s[q:q + 1].astype(np.float32))[:, None] / 255
        gt = torch.from_numpy(fls[q:q + 1].copy())
        v = torch.from_numpy(vds[q:q + 1].copy())[:, None].float()
        if aug:
            i1, i2, gt, v = augment(i1, i2, gt, v, rng, 1.0)
        v = v * ((gt * cfg.downsample).norm(dim=1, keepdim=True) < MAX_FLOW_PX).float()
        x1, x2 = 2 * i1 - 1, 2 * i2 - 1
        seed = prior_seed(prior, x1, x2, cfg) if prior is not None else None
        preds = model(x1, x2, stop_rule=True, flow_init=seed)
        fgrid, lbg = preds[-1]
        err = ((fg.upsample(fgrid * 8, 8) - gt) * cfg.downsample).abs()
        out.append({"feat": F.relu(captured["h1"])[0].half(), "err": err[0].half(), "valid": v[0, 0] > 0.5,
                    "corner": corner_mask(i1, corners) & (v[0, 0] > 0.5), "log_b": lbg[0].clone()})
    hook.remove()
    return out


def readout(feat, w, b):
    """Head features (N,32,gh,gw) → confidence (N,2,H,W) at the network's input resolution, as the C++ network:
    log_b = head2's log-b rows, bilinear ×8, clamp, c = exp(−exp(log_b)/B0)."""
    lb = F.conv2d(feat, w, b, padding=1)
    return fg.confidence_from_logb(fg.upsample(lb, 8))


def batch(items, idx):
    return (torch.stack([items[i]["feat"] for i in idx]).float(), torch.stack([items[i]["err"] for i in idx]).float(),
            torch.stack([items[i]["valid"] for i in idx]), torch.stack([items[i]["corner"] for i in idx]))


def bce_loss(c, err, valid, corner, tau: float):
    y = (err < tau).float()
    c = c.clamp(1e-4, 1 - 1e-4)
    bce = -(y * torch.log(c) + (1 - y) * torch.log(1 - c)).mean(1)  # (N,H,W), mean of the axes
    lv = bce[valid].mean() if valid.any() else bce.sum() * 0
    lc = bce[corner].mean() if corner.any() else lv
    return 0.5 * lv + 0.5 * lc


def ranking_auc(score_right, score_wrong) -> float:
    """P(a right sample scores higher than a wrong one), ties ½ (Mann–Whitney; eval/statistics.hpp's ranking_auc)."""
    n1, n0 = score_right.numel(), score_wrong.numel()
    if n1 == 0 or n0 == 0:
        return float("nan")
    s = torch.cat([score_right, score_wrong]).double()
    order = torch.argsort(s)
    ranks = torch.empty_like(s)
    ranks[order] = torch.arange(1, s.numel() + 1, dtype=torch.float64)
    uniq, inv, counts = torch.unique(s, return_inverse=True, return_counts=True)  # average ranks over ties
    sums = torch.zeros(uniq.numel(), dtype=torch.float64).scatter_add_(0, inv, ranks)
    ranks = (sums / counts)[inv]
    return float((ranks[:n1].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


@torch.no_grad()
def metrics(items, w, b, tau: float):
    """Held-out: loss, and at valid pixels and at corners the AUC of min(c_x, c_y) for ‖e‖ < 2 px against the rest,
    the mean min(c) of both groups, and the top-25 % most-confident EPE over the all-pixel EPE."""
    cs, es, vs, ks, loss = [], [], [], [], 0.0
    for o in range(0, len(items), 16):
        f, e, v, k = batch(items, range(o, min(o + 16, len(items))))
        c = readout(f, w, b)
        loss += bce_loss(c, e, v, k, tau).item() * f.shape[0]
        cs.append(c.min(1).values)
        es.append(e.norm(dim=1))
        vs.append(v)
        ks.append(k)
    c, e, v, k = torch.cat(cs), torch.cat(es), torch.cat(vs), torch.cat(ks)
    r = {"loss": loss / len(items)}
    for name, m in (("pixels", v), ("corners", k)):
        cm, em = c[m], e[m]
        right = em < CORRECT_PX
        r[name] = {"auc": ranking_auc(cm[right], cm[~right]), "c_right": cm[right].mean().item(),
                   "c_wrong": cm[~right].mean().item(), "right": right.float().mean().item(),
                   "top25_ratio": em[torch.argsort(cm, descending=True)[:max(1, em.numel() // 4)]].mean().item()
                   / em.mean().item()}
    return r


def load_or_extract(path, model, prior, arrays_fn, aug: bool, corners: int, seed: int):
    if os.path.exists(path):
        return torch.load(path)
    t0 = time.time()
    items = extract(model, prior, arrays_fn(), np.random.default_rng(seed), aug, corners)
    torch.save(items, path)
    log(f"extracted {len(items)} pairs → {path} in {time.time() - t0:.0f} s")
    return items


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", required=True, help="the FlowGRU export whose confidence readout is re-fitted")
    ap.add_argument("--prior", default=None, help="the cascade's prior network (its flow seeds --weights)")
    ap.add_argument("--render", default="build/tools/flowslam_render/flowslam_render")
    ap.add_argument("--work-dir", default="/tmp/flowslam_conf")
    ap.add_argument("--out-dir", default="models/flow_conf")
    ap.add_argument("--pairs", type=int, default=1024)
    ap.add_argument("--chunk", type=int, default=64)
    ap.add_argument("--seed-base", type=int, default=50000)
    ap.add_argument("--heldout", type=int, default=96)
    ap.add_argument("--heldout-seed", type=int, default=8)
    ap.add_argument("--crop", default="384x288")
    ap.add_argument("--texture-dir", default="")
    ap.add_argument("--corners", type=int, default=360, help="corner pixels per pair in the loss (1000 per 640×480 frame)")
    ap.add_argument("--tau", type=float, default=math.sqrt(2.0), help="per-axis error (px) counted right")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    os.makedirs(a.work_dir, exist_ok=True)
    os.makedirs(a.out_dir, exist_ok=True)

    model = load_weights(a.weights).eval()
    step_w = int(read_safetensors(a.weights)[1].get("step", -1))
    prior = load_weights(a.prior).eval() if a.prior else None
    ds = model.cfg.downsample

    def train_arrays():
        parts = []
        for c in range(a.pairs // a.chunk):
            d = os.path.join(a.work_dir, "chunk_tmp")
            render_pairs(a.render, d, a.chunk, a.seed_base + c, a.crop, a.texture_dir)
            parts.append(load_chunk(d, ds))
            shutil.rmtree(d, ignore_errors=True)
        return [np.concatenate([p[k] for p in parts]) for k in range(5)]

    def held_arrays():
        d = os.path.join(a.work_dir, "heldout_tmp")
        render_pairs(a.render, d, a.heldout, a.heldout_seed, a.crop)
        arr = load_chunk(d, ds)
        shutil.rmtree(d, ignore_errors=True)
        return arr

    held = load_or_extract(os.path.join(a.work_dir, "heldout.pt"), model, prior, held_arrays, False, a.corners, 1)
    train = load_or_extract(os.path.join(a.work_dir, "features.pt"), model, prior, train_arrays, True, a.corners, 2)

    w0 = model.update.head2.weight[2:4].detach().clone()
    b0 = model.update.head2.bias[2:4].detach().clone()
    before = metrics(held, w0, b0, a.tau)
    log(f"before: {json.dumps(before)}")
    w, b = w0.clone().requires_grad_(True), b0.clone().requires_grad_(True)
    opt = torch.optim.Adam([w, b], lr=a.lr)
    rng = np.random.default_rng(3)
    t0 = time.time()
    for step in range(1, a.steps + 1):
        for g in opt.param_groups:
            g["lr"] = a.lr * 0.5 * (1 + math.cos(math.pi * step / a.steps))
        f, e, v, k = batch(train, rng.integers(0, len(train), size=a.batch))
        loss = bce_loss(readout(f, w, b), e, v, k, a.tau)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % 250 == 0 or step == a.steps:
            m = metrics(held, w.detach(), b.detach(), a.tau)
            log(f"step {step}: train loss {loss.item():.4f} | held-out loss {m['loss']:.4f}, corner AUC "
                f"{m['corners']['auc']:.3f}, pixel AUC {m['pixels']['auc']:.3f} ({time.time() - t0:.0f} s)")
    after = metrics(held, w.detach(), b.detach(), a.tau)
    log(f"after: {json.dumps(after)}")

    with torch.no_grad():
        model.update.head2.weight[2:4] = w.detach()
        model.update.head2.bias[2:4] = b.detach()
    meta = {"weights_from": f"{a.weights} (step {step_w})", "confidence": f"BCE on |e_axis| < {a.tau:.4f} px, "
            f"{len(train)} pairs, {a.steps} steps (tools/training/train_confidence.py)"}
    if prior is not None:
        meta["prior"] = a.prior
    print("wrote", *export(model, a.out_dir, step_w, meta))
    if prior is not None:
        prior_step = int(read_safetensors(a.prior)[1].get("step", -1))
        print("wrote", export_cascade_testvector(prior, model, a.out_dir, (prior_step, step_w)))
    with open(os.path.join(a.out_dir, f"{model.cfg.name}_confidence_fit.json"), "w") as fo:
        json.dump({"args": vars(a), "before": before, "after": after}, fo, indent=1)


if __name__ == "__main__":
    main()

# SPDX-License-Identifier: BSD-3-Clause
# FlowGRU trainer: streams generator shards (rolling, bounded disk), augments, RAFT sequence + Laplace NLL loss, resumes.
"""Train FlowGRU on pairs streamed from `flowslam_render --training-pairs` (see docs/training.md).

  nohup nice -n 10 /usr/bin/python3 tools/training/train.py --render build-train/tools/flowslam_render/flowslam_render \
      > models/flow/train_stdout.log 2>&1 &

Resumes automatically from --state when it exists. Data: a producer thread runs the generator for one
chunk of --chunk pairs at a time (seed = --seed-base + chunk index, so every chunk is new data) into
--work-dir/chunk_NNNNNN; the trainer loads a finished chunk, box-downsamples it to the network input
resolution, puts it in an in-memory replay buffer (--buffer pairs) and deletes the chunk folder at once.
At most 2 finished chunks + 1 in production are on disk (≈ 80 MB each at 384×288). The producer waits
while fewer than --reuse×chunk samples were drawn since its last chunk (bounds its CPU use).
"""
from __future__ import annotations

import argparse
import csv
import ctypes
import math
import os
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import flowgru as fg  # noqa: E402
from export import DEFAULT_DROID_FNET, export, export_cascade_testvector, load_weights, make_model  # noqa: E402
from safetensors_io import read_safetensors  # noqa: E402

HELDOUT_SEED = 7  # training chunk seeds are >= --seed-base (default 1000): never overlap
MAX_FLOW_PX = 250.0  # full-resolution GT flow beyond this is ignored (RAFT uses 400 at its scale)


def rss_mb() -> float:
    """Resident set size of this process (Linux /proc), MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def trim_heap() -> None:
    """Returns freed heap pages to the OS (glibc malloc_trim): the 80 MB chunk loads fragment the heap."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except OSError:
        pass


def log(msg: str) -> None:
    print(time.strftime("%H:%M:%S"), msg, flush=True)


# ----------------------------------------------------------------------------------------------------------
# Data
def load_chunk(d: str, ds: int):
    """Reads all shards of a finished generator folder → (img1, img2 float16 (N,h,w) 0..255, flow float32
    (N,2,h,w) in input-resolution px, valid uint8 (N,h,w), source uint8 (N,)) at the network input
    resolution: images box-averaged ds×ds; flow = mean of the ds×ds block / ds, valid = all ds² valid."""
    names = [ln.split()[0] for ln in open(os.path.join(d, "index.txt")) if ln.strip()]
    out = [[], [], [], [], []]
    for nm in names:
        p = lambda s: os.path.join(d, f"{nm}_{s}.npy")  # noqa: E731
        i1, i2 = np.load(p("image1")), np.load(p("image2"))
        mk, fl, src = np.load(p("mask")), np.load(p("flow")), np.load(p("source"))
        n, h, w = i1.shape
        hh, ww = h // ds, w // ds

        def box(a):
            a = a[:, :hh * ds, :ww * ds].astype(np.float32)
            return a.reshape(n, hh, ds, ww, ds).mean(axis=(2, 4))
        out[0].append(box(i1).astype(np.float16))
        out[1].append(box(i2).astype(np.float16))
        fx = box(fl[..., 0]) / ds
        fy = box(fl[..., 1]) / ds
        out[2].append(np.stack([fx, fy], 1).astype(np.float32))
        out[3].append((box(mk) > 0.999).astype(np.uint8))
        out[4].append(src.astype(np.uint8))
    return [np.concatenate(a, 0) for a in out]


def render_pairs(render: str, out: str, pairs: int, seed: int, crop: str, texture_dir: str = "") -> None:
    """One generator call into a fresh folder `out`: `pairs` training pairs of `seed` in one shard (raises on failure)."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [render, "--training-pairs", out, "--pairs", str(pairs), "--per-shard", str(pairs), "--crop", crop,
           "--seed", str(seed), "--quiet"]
    if texture_dir:
        cmd += ["--texture-dir", texture_dir]
    subprocess.run(cmd, check=True, env=dict(os.environ, OPENCV_FOR_THREADS_NUM="1"))


class Producer(threading.Thread):
    """Runs the generator chunk by chunk into work_dir; a finished chunk is renamed chunk_NNNNNN."""

    def __init__(self, args, first_chunk: int):
        super().__init__(daemon=True)
        self.a, self.next = args, first_chunk
        self.drawn = 0  # samples drawn by the trainer since the last chunk started
        self.lock = threading.Lock()
        self.stop = False
        self.failures = 0

    def ready(self):
        return sorted(x for x in os.listdir(self.a.work_dir) if x.startswith("chunk_") and not x.endswith("_tmp"))

    def run(self):
        a = self.a
        env = dict(os.environ, OPENCV_FOR_THREADS_NUM="1")
        first = True
        while not self.stop:
            with self.lock:
                want = first or self.drawn >= a.reuse * a.chunk
            if len(self.ready()) >= 2 or not want:
                time.sleep(0.5)
                continue
            first = False
            idx = self.next
            tmp = os.path.join(a.work_dir, f"chunk_{idx:06d}_tmp")
            shutil.rmtree(tmp, ignore_errors=True)
            cmd = ["nice", "-n", "5", a.render, "--training-pairs", tmp, "--pairs", str(a.chunk), "--per-shard",
                   str(a.chunk), "--crop", a.crop, "--seed", str(a.seed_base + idx), "--quiet"]
            if a.texture_dir:
                cmd += ["--texture-dir", a.texture_dir]
            r = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            if r.returncode != 0:
                self.failures += 1
                log(f"generator failed (rc {r.returncode}): {r.stderr.strip()[-300:]}")
                shutil.rmtree(tmp, ignore_errors=True)
                time.sleep(5)
                continue
            os.replace(tmp, os.path.join(a.work_dir, f"chunk_{idx:06d}"))
            with self.lock:
                self.drawn = 0
                self.next = idx + 1


class ReplayBuffer:
    def __init__(self, cap: int):
        self.cap, self.n, self.pos = cap, 0, 0
        self.data = None

    def add(self, arrays):
        m = arrays[0].shape[0]
        if self.data is None:
            self.data = [np.zeros((self.cap,) + a.shape[1:], a.dtype) for a in arrays]
        for k in range(m):
            for d, a in zip(self.data, arrays):
                d[self.pos] = a[k]
            self.pos = (self.pos + 1) % self.cap
            self.n = min(self.n + 1, self.cap)

    def sample(self, b: int, rng: np.random.Generator, sources=None):
        """b random pairs; with `sources`, only pairs whose generator source (data[4]) is listed."""
        if sources is None:
            idx = rng.integers(0, self.n, size=b)
        else:
            ok = np.flatnonzero(np.isin(self.data[4][:self.n], sources))
            idx = ok[rng.integers(0, len(ok), size=b)] if len(ok) else rng.integers(0, self.n, size=b)
        return [d[idx] for d in self.data]


# ----------------------------------------------------------------------------------------------------------
# Augmentation (on the network-input-resolution batch, gray in [0, 1])
def gaussian_blur(x, sigma: float):
    k = 5
    t = torch.arange(k, dtype=torch.float32) - k // 2
    g = torch.exp(-t ** 2 / (2 * sigma ** 2))
    g = g / g.sum()
    x = F.conv2d(F.pad(x, (2, 2, 0, 0), mode="reflect"), g.view(1, 1, 1, k))
    return F.conv2d(F.pad(x, (0, 0, 2, 2), mode="reflect"), g.view(1, 1, k, 1))


def augment(i1, i2, flow, valid, rng: np.random.Generator, strength: float = 1.0):
    """i1, i2 (B,1,h,w) in [0,1]; flow (B,2,h,w); valid (B,1,h,w). Returns augmented copies. Every
    photometric / textureless-patch augmentation is applied with its probability × `strength` ∈ [0, 1]."""
    b, _, h, w = i1.shape
    out1, out2 = [], []
    for k in range(b):
        a, c = i1[k:k + 1], i2[k:k + 1]
        # geometric: flips (flow sign follows)
        if rng.random() < 0.5:
            a, c = a.flip(3), c.flip(3)
            flow[k] = flow[k].flip(2)
            flow[k, 0] = -flow[k, 0]
            valid[k] = valid[k].flip(2)
        if rng.random() < 0.1:
            a, c = a.flip(2), c.flip(2)
            flow[k] = flow[k].flip(1)
            flow[k, 1] = -flow[k, 1]
            valid[k] = valid[k].flip(1)
        # textureless patches: the same rectangle flattened in both frames, or an occluder in frame 2 only
        for img_sel, prob in (("both", 0.3), ("second", 0.15)):
            if rng.random() < prob * strength:
                ph, pw = int(rng.uniform(0.15, 0.45) * h), int(rng.uniform(0.15, 0.45) * w)
                y0, x0 = int(rng.integers(0, h - ph)), int(rng.integers(0, w - pw))
                imgs = [a, c] if img_sel == "both" else [c]
                for im in imgs:
                    val = im[..., y0:y0 + ph, x0:x0 + pw].mean()
                    im[..., y0:y0 + ph, x0:x0 + pw] = val + 0.003 * torch.randn(1, 1, ph, pw)
        # photometric: shared base + per-frame jitter
        if rng.random() >= strength:  # photometrically clean pair
            out1.append(a)
            out2.append(c)
            continue
        dark = rng.random() < 0.1
        g0 = rng.uniform(0.15, 0.45) if dark else rng.uniform(0.6, 1.4)
        gm0, b0 = rng.uniform(0.7, 1.4), rng.uniform(-0.1, 0.1)
        noise = rng.uniform(0.0, 0.04) if rng.random() < 0.6 else 0.0
        res = []
        for im in (a, c):
            g = g0 * rng.uniform(0.9, 1.1)
            gm = gm0 * rng.uniform(0.95, 1.05)
            bi = b0 + rng.uniform(-0.03, 0.03)
            im = (g * im.clamp(0, 1) ** gm + bi)
            if rng.random() < 0.2:
                im = gaussian_blur(im, rng.uniform(0.5, 1.5))
            if noise > 0:
                im = im + noise * torch.randn_like(im)
            im = im.clamp(0, 1)
            if dark:
                im = torch.round(im * 255) / 255
            res.append(im)
        out1.append(res[0])
        out2.append(res[1])
    return torch.cat(out1), torch.cat(out2), flow, valid


# ----------------------------------------------------------------------------------------------------------
# Loss and metrics
def sequence_loss(model, preds, gt, valid, gamma: float, w_conf: float):
    """RAFT sequence L1 loss (full-resolution px, mean of the axes over valid pixels) with weights
    γ^(K−1−k), plus the Laplace NLL |e|/b + log b per axis on the detached error of each iteration."""
    s, ds = 8, model.cfg.downsample
    k_n = len(preds)
    vm = valid.float()
    nv = vm.sum().clamp_min(1.0)
    lf, lc = 0.0, 0.0
    for k, (fg_grid, lb_grid) in enumerate(preds):
        wk = gamma ** (k_n - 1 - k)
        e = (fg.upsample(fg_grid * s, s) - gt).abs() * ds  # full-resolution px
        lb = fg.upsample(lb_grid, s).clamp(fg.LOGB_MIN, fg.LOGB_MAX)
        lf = lf + wk * (e.mean(1, keepdim=True) * vm).sum() / nv
        nll = e.detach() * torch.exp(-lb) + lb
        lc = lc + wk * (nll.mean(1, keepdim=True) * vm).sum() / nv
    return lf + w_conf * lc, lf, lc


@torch.no_grad()
def prior_seed(prior, x1, x2, cfg, stop_rule: bool = True):
    """The frozen prior network's flow for prepared inputs x1, x2 of `cfg` (N,1,H,W), on cfg's grid in its cells
    (flowgru.cascade's seed): the prior sees the inputs box-averaged to its own resolution (prepare_input is linear,
    so pooling the prepared input equals preparing the pooled frame)."""
    r = prior.cfg.downsample // cfg.downsample
    xp1, xp2 = (F.avg_pool2d(x1, r), F.avg_pool2d(x2, r)) if r > 1 else (x1, x2)
    return fg.seed_on_grid(prior(xp1, xp2, stop_rule=stop_rule)[-1][0], prior.cfg, cfg)


@torch.no_grad()
def evaluate(model, held, iters: int, batch: int = 16, prior=None):
    """Held-out metrics in full-resolution px: EPE, zero-flow EPE, EPE by confidence quartile (q1 = most
    confident 25 % of valid pixels by b_x + b_y), and the stop-rule EPE with its mean iteration count. With a
    `prior` network, every pair starts from its seed (prior_seed)."""
    model.eval()
    s, ds = 8, model.cfg.downsample
    epes, zeros, bs, epes_stop, its, srcs = [], [], [], [], [], []
    i1, i2, fl, vd, sr = held
    for o in range(0, i1.shape[0], batch):
        x1 = torch.from_numpy(i1[o:o + batch].astype(np.float32))[:, None] / 255 * 2 - 1
        x2 = torch.from_numpy(i2[o:o + batch].astype(np.float32))[:, None] / 255 * 2 - 1
        gt = torch.from_numpy(fl[o:o + batch])
        v = torch.from_numpy(vd[o:o + batch]).bool()
        seed = prior_seed(prior, x1, x2, model.cfg) if prior is not None else None
        fgrid, lbg = model(x1, x2, iters=iters, flow_init=seed)[-1]
        e = ((fg.upsample(fgrid * s, s) - gt) * ds).norm(dim=1)
        bsum = torch.exp(fg.upsample(lbg, s).clamp(fg.LOGB_MIN, fg.LOGB_MAX)).sum(1)
        epes.append(e[v])
        srcs.append(torch.from_numpy(sr[o:o + batch].astype(np.int64))[:, None, None].expand_as(v)[v])
        zeros.append((gt * ds).norm(dim=1)[v])
        bs.append(bsum[v])
        for q in range(x1.shape[0]):  # stop rule is per pair
            p = model(x1[q:q + 1], x2[q:q + 1], stop_rule=True,
                      flow_init=None if seed is None else prior_seed(prior, x1[q:q + 1], x2[q:q + 1], model.cfg))
            its.append(len(p))
            e2 = ((fg.upsample(p[-1][0] * s, s) - gt[q:q + 1]) * ds).norm(dim=1)
            epes_stop.append(e2[v[q:q + 1]])
    e, z, b, sc = torch.cat(epes), torch.cat(zeros), torch.cat(bs), torch.cat(srcs)
    order = torch.argsort(b)
    qs = [e[c].mean().item() for c in torch.chunk(order, 4)]
    model.train()
    return {"epe": e.mean().item(), "zero_epe": z.mean().item(), "q1": qs[0], "q2": qs[1], "q3": qs[2],
            "q4": qs[3], "epe_stop": torch.cat(epes_stop).mean().item(), "iters_stop": float(np.mean(its)),
            "within2": (e < 2).float().mean().item(), "epe_scene": e[sc == 0].mean().item(),
            "epe_synth": e[sc != 0].mean().item()}


# ----------------------------------------------------------------------------------------------------------
def save_state(path, model, opt, step, next_chunk, wall, args):
    st = {"model": model.state_dict(), "opt": opt.state_dict(), "step": step, "next_chunk": next_chunk,
          "wall": wall, "cfg": vars(model.cfg) if not hasattr(model.cfg, "__dataclass_fields__")
          else {k: getattr(model.cfg, k) for k in model.cfg.__dataclass_fields__}, "args": vars(args)}
    tmp = path + ".tmp"
    torch.save(st, tmp)
    os.replace(tmp, path)


def warm_start(model, st) -> str:
    """Copies the tensors of checkpoint `st` into `model`: equal shapes whole; where only the input-channel
    dimension (dim 1) grew (e.g. the motion encoder's correlation input with one more pyramid level), the old
    channels are copied and the new ones start at zero (they contribute nothing until trained)."""
    src = st["model"] if "model" in st else st
    own = model.state_dict()
    copied, padded = 0, []
    for k, t in own.items():
        if k not in src:
            continue
        s = src[k]
        if s.shape == t.shape:
            own[k] = s.clone()
            copied += 1
        elif s.dim() == t.dim() and s.dim() >= 2 and s.shape[0] == t.shape[0] and s.shape[2:] == t.shape[2:] \
                and s.shape[1] < t.shape[1]:
            own[k] = torch.zeros_like(t)
            own[k][:, :s.shape[1]] = s
            padded.append(k)
    model.load_state_dict(own)
    return f"{copied} tensors copied, zero-padded inputs of {padded or 'none'}, {len(own) - copied - len(padded)} fresh"


def lr_at(step, a):
    if step < a.warmup:
        return a.lr * (step + 1) / a.warmup
    t = min(1.0, (step - a.warmup) / max(1, a.steps - a.warmup))
    return a.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * t)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="s", choices=sorted(fg.CONFIGS))
    ap.add_argument("--render", default="build-train/tools/flowslam_render/flowslam_render")
    ap.add_argument("--work-dir", default="/tmp/flowslam_train")
    ap.add_argument("--out-dir", default="models/flow")
    ap.add_argument("--state", default=None, help="checkpoint (default OUT_DIR/train_state.pt)")
    ap.add_argument("--log", default=None, help="CSV log (default OUT_DIR/train_log.csv)")
    ap.add_argument("--steps", type=int, default=60000, help="schedule length (cosine decay end)")
    ap.add_argument("--init-from", default=None,
                    help="warm start (only when --state does not exist yet): a trainer checkpoint (train_state.pt) or a "
                         "saved state_dict of another config; tensors of equal shape are copied, a larger input "
                         "dimension is zero-padded")
    ap.add_argument("--prior", default=None,
                    help="a frozen coarser FlowGRU export (.safetensors) whose stop-rule flow seeds every training "
                         "and held-out pair (the cascade of FlowGRUNet::set_prior); exports also write the cascade "
                         "test vector")
    ap.add_argument("--droid-fnet", default=DEFAULT_DROID_FNET,
                    help="DROID's feature encoder, for configs whose matcher is droid_fnet (s_fine_droid)")
    ap.add_argument("--stop-at", type=int, default=None, help="exit after this global step (smoke runs)")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--iters", type=int, default=6, help="fixed K during training")
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--aug-ramp", type=int, default=6000, help="augmentation probability ramps 0 → 1 over these steps")
    ap.add_argument("--stage1", type=int, default=4000, help="steps on homography + layered pairs only")
    ap.add_argument("--wd", type=float, default=1e-4)
    ap.add_argument("--gamma", type=float, default=0.8)
    ap.add_argument("--w-conf", type=float, default=0.2)
    ap.add_argument("--clip", type=float, default=1.0)
    ap.add_argument("--crop", default="384x288", help="generator crop (full resolution)")
    ap.add_argument("--texture-dir", default="",
                    help="photographs for the generator's textures (flowslam_render --texture-dir, e.g. "
                         "/usr/share/doc/opencv-doc/examples/data from Debian's opencv-doc); the held-out set keeps "
                         "the procedural textures")
    ap.add_argument("--chunk", type=int, default=64, help="pairs per generator call")
    ap.add_argument("--buffer", type=int, default=1024, help="replay buffer size (pairs)")
    ap.add_argument("--reuse", type=float, default=6.0, help="samples drawn per produced pair before the next chunk")
    ap.add_argument("--seed-base", type=int, default=1000)
    ap.add_argument("--heldout", type=int, default=32)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--log-every", type=int, default=250)
    ap.add_argument("--ckpt-min", type=float, default=5.0)
    ap.add_argument("--export-min", type=float, default=20.0)
    a = ap.parse_args()
    a.state = a.state or os.path.join(a.out_dir, "train_state.pt")
    a.log = a.log or os.path.join(a.out_dir, "train_log.csv")
    torch.set_num_threads(a.threads)
    os.makedirs(a.out_dir, exist_ok=True)
    os.makedirs(a.work_dir, exist_ok=True)
    if not os.access(a.render, os.X_OK):
        sys.exit(f"generator not found: {a.render} (build it: see docs/training.md)")

    cfg = fg.CONFIGS[a.config]
    model = make_model(cfg, a.droid_fnet)
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=a.wd)
    step, next_chunk, wall0 = 0, 0, 0.0
    if os.path.exists(a.state):
        st = torch.load(a.state, map_location="cpu")
        model.load_state_dict(st["model"])
        opt.load_state_dict(st["opt"])
        step, next_chunk, wall0 = st["step"], st["next_chunk"], st["wall"]
        log(f"resumed {a.state}: step {step}, next chunk {next_chunk}, {wall0:.0f} s trained")
    elif a.init_from:
        log(f"warm start from {a.init_from}: {warm_start(model, torch.load(a.init_from, map_location='cpu'))}")
    log(f"{cfg.name}: {fg.count_params(model)} params, config {cfg.to_json()}")
    prior, prior_step = None, -1
    if a.prior:
        prior = load_weights(a.prior).eval()
        prior_step = int(read_safetensors(a.prior)[1].get("step", -1))
        for prm in prior.parameters():
            prm.requires_grad_(False)
        assert prior.cfg.scale % cfg.scale == 0 and prior.cfg.downsample % cfg.downsample == 0, "prior must be coarser"
        log(f"prior {a.prior}: {prior.cfg.name}, {prior.cfg.scale} px cells, frozen")

    def export_all(step_, wall_):
        export(model, a.out_dir, step_, {"wall_s": f"{wall_:.0f}"} | ({"prior": a.prior} if prior else {}))
        if prior is not None:
            export_cascade_testvector(prior, model, a.out_dir, (prior_step, step_))
        model.train()

    # held-out batch: fixed seed, cached
    hpath = os.path.join(a.work_dir, f"heldout_seed{HELDOUT_SEED}_{a.crop}_{a.heldout}_ds{cfg.downsample}.npz")
    if not os.path.exists(hpath):
        hd = os.path.join(a.work_dir, "heldout_tmp")
        render_pairs(a.render, hd, a.heldout, HELDOUT_SEED, a.crop)
        np.savez(hpath, *load_chunk(hd, cfg.downsample))
        shutil.rmtree(hd, ignore_errors=True)
    hz = np.load(hpath)
    held = [hz[f"arr_{k}"] for k in range(5)]

    # stale chunks from an interrupted run are dropped (their seeds are re-generated)
    for x in os.listdir(a.work_dir):
        if x.startswith("chunk_"):
            shutil.rmtree(os.path.join(a.work_dir, x), ignore_errors=True)
    prod = Producer(a, next_chunk)
    prod.start()
    buf = ReplayBuffer(a.buffer)
    rng = np.random.default_rng(12345 + step)
    torch.manual_seed(12345 + step)

    new_log = not os.path.exists(a.log)
    logf = open(a.log, "a", newline="")
    wr = csv.writer(logf)
    if new_log:
        wr.writerow(["step", "wall_s", "loss", "flow_loss", "conf_loss", "train_epe", "epe", "zero_epe", "epe_q1",
                     "epe_q2", "epe_q3", "epe_q4", "epe_stop", "iters_stop", "within2", "epe_scene", "epe_synth", "s_per_step",
                     "pairs_seen"])
        logf.flush()

    consumed = next_chunk

    def take_chunks(block: bool):
        nonlocal consumed
        while True:
            r = prod.ready()
            for name in r:
                d = os.path.join(a.work_dir, name)
                buf.add(load_chunk(d, cfg.downsample))
                shutil.rmtree(d, ignore_errors=True)
                consumed = int(name.split("_")[1]) + 1
                trim_heap()
            if buf.n > 0 or not block:
                return
            time.sleep(0.5)

    take_chunks(block=True)
    t_start = time.time()
    last_ckpt = last_export = time.time()
    acc = {"loss": 0.0, "lf": 0.0, "lc": 0.0, "epe": 0.0, "n": 0, "t": 0.0}
    model.train()
    if step == 0:
        ev = evaluate(model, held, a.iters, prior=prior)
        wr.writerow([0, 0.0, "", "", "", "", f"{ev['epe']:.4f}", f"{ev['zero_epe']:.4f}", f"{ev['q1']:.4f}",
                     f"{ev['q2']:.4f}", f"{ev['q3']:.4f}", f"{ev['q4']:.4f}", f"{ev['epe_stop']:.4f}",
                     f"{ev['iters_stop']:.2f}", f"{ev['within2']:.4f}", f"{ev['epe_scene']:.4f}",
                     f"{ev['epe_synth']:.4f}", "", 0])
        logf.flush()
        log(f"step 0: held-out EPE {ev['epe']:.2f} px, zero-flow {ev['zero_epe']:.2f} px")
    while True:
        if a.stop_at is not None and step >= a.stop_at:
            break
        take_chunks(block=False)
        t0 = time.time()
        # curriculum: homography + layered pairs only (sources 1, 2) for the first --stage1 steps
        i1, i2, fl, vd, _ = buf.sample(a.batch, rng, [1, 2] if step < a.stage1 else None)
        with prod.lock:
            prod.drawn += a.batch
        i1 = torch.from_numpy(i1.astype(np.float32))[:, None] / 255
        i2 = torch.from_numpy(i2.astype(np.float32))[:, None] / 255
        gt = torch.from_numpy(fl.copy())
        v = torch.from_numpy(vd.copy())[:, None].float()
        i1, i2, gt, v = augment(i1, i2, gt, v, rng, min(1.0, step / max(1, a.aug_ramp)))
        v = v * ((gt * cfg.downsample).norm(dim=1, keepdim=True) < MAX_FLOW_PX).float()
        for g in opt.param_groups:
            g["lr"] = lr_at(step, a)
        x1, x2 = 2 * i1 - 1, 2 * i2 - 1
        seed = prior_seed(prior, x1, x2, cfg) if prior is not None else None
        preds = model(x1, x2, iters=a.iters, flow_init=seed)
        loss, lf, lc = sequence_loss(model, preds, gt, v, a.gamma, a.w_conf)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), a.clip)
        opt.step()
        step += 1
        with torch.no_grad():
            e = ((fg.upsample(preds[-1][0] * 8, 8) - gt) * cfg.downsample).norm(dim=1, keepdim=True)
            tepe = ((e * v).sum() / v.sum().clamp_min(1)).item()
        dt = time.time() - t0
        for k_, val in (("loss", loss.item()), ("lf", float(lf)), ("lc", float(lc)), ("epe", tepe), ("t", dt)):
            acc[k_] += val
        acc["n"] += 1
        now = time.time()
        wall = wall0 + now - t_start
        if step % a.log_every == 0 or (a.stop_at is not None and step >= a.stop_at):
            ev = evaluate(model, held, a.iters, prior=prior)
            n = max(1, acc["n"])
            wr.writerow([step, f"{wall:.1f}", f"{acc['loss'] / n:.4f}", f"{acc['lf'] / n:.4f}", f"{acc['lc'] / n:.4f}",
                         f"{acc['epe'] / n:.4f}", f"{ev['epe']:.4f}", f"{ev['zero_epe']:.4f}", f"{ev['q1']:.4f}",
                         f"{ev['q2']:.4f}", f"{ev['q3']:.4f}", f"{ev['q4']:.4f}", f"{ev['epe_stop']:.4f}",
                         f"{ev['iters_stop']:.2f}", f"{ev['within2']:.4f}", f"{ev['epe_scene']:.4f}",
                         f"{ev['epe_synth']:.4f}", f"{acc['t'] / n:.3f}", consumed * a.chunk])
            logf.flush()
            log(f"step {step}: loss {acc['loss'] / n:.3f} train EPE {acc['epe'] / n:.2f} | held-out EPE {ev['epe']:.2f} "
                f"(scene {ev['epe_scene']:.2f}, homography+layered {ev['epe_synth']:.2f}) "
                f"(zero {ev['zero_epe']:.2f}, stop-rule {ev['epe_stop']:.2f} @ {ev['iters_stop']:.1f} it) q1..q4 "
                f"{ev['q1']:.2f}/{ev['q2']:.2f}/{ev['q3']:.2f}/{ev['q4']:.2f} | {acc['t'] / n:.3f} s/step, "
                f"chunks {consumed}, lr {lr_at(step, a):.2e}, rss {rss_mb():.0f} MB")
            acc = {k_: 0.0 for k_ in acc}
            acc["n"] = 0
        if now - last_ckpt > a.ckpt_min * 60:
            save_state(a.state, model, opt, step, consumed, wall, a)
            last_ckpt = now
        if now - last_export > a.export_min * 60:
            export_all(step, wall)
            last_export = now
            log(f"exported at step {step}")
    wall = wall0 + time.time() - t_start
    save_state(a.state, model, opt, step, consumed, wall, a)
    export_all(step, wall)
    prod.stop = True
    log(f"done at step {step}, {wall:.0f} s trained; state {a.state}")


if __name__ == "__main__":
    main()

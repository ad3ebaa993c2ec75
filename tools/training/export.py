# SPDX-License-Identifier: BSD-3-Clause
# Export FlowGRU weights to safetensors and write the C++ parity test vector (fixed input pair → intermediates).
"""Usage: python3 tools/training/export.py [--state models/flow/train_state.pt] [--out-dir models/flow]

Weights: one F32 tensor per PyTorch parameter, named exactly as in FlowGRU.state_dict() (e.g.
"encoder.e1.weight" (16,1,3,3), "update.gru_q_dw.weight" (80,1,3,3)); conv weights are (Cout, Cin/groups,
kh, kw), biases (Cout,). __metadata__ holds "config" (FlowGRUConfig JSON), "step", "format".

Test vector (`<name>_testvector.safetensors`): a deterministic gray pair of 16×12 grid cells — 256×192 px for S,
128×96 for the fine grid — (image2 = image1 sampled
at a sub-pixel shift plus a rotation, so the flow is smooth and non-trivial), run for
TESTVECTOR_ITERS fixed iterations and once with the stop rule. Tensors (all NCHW F32; shapes for S):
  input.image1, input.image2   (1,1,192,256)  raw gray 0..255 at full resolution
  input.x1, input.x2           (1,1,96,128)   prepare_input() output (box /2, 2·g/255−1)
  enc.fmap1, enc.fmap2         (1,D,12,16)    unit-norm features
  enc.hidden0, enc.context     (1,32,12,16), (1,16,12,16) of image1
  corr.level0                  (192,1,12,16)  sqrt(D)·f1ᵀf2, row = source cell i·16 + j
  iter0.lookup                 (1,147,12,16)  lookup at coords1 = coords0
  iter0.hidden, iter0.delta, iter0.log_b      after the first update
  out.flow_grid, out.log_b_grid (1,2,12,16)   after TESTVECTOR_ITERS iterations (cells / log px)
  out.flow, out.log_b, out.confidence (1,2,192,256) full resolution (px)
  stop.iterations (1,), stop.flow_grid (1,2,12,16)   with the stop rule (mean |Δ|·16 < 0.5 px or 20)
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import flowgru as fg  # noqa: E402
from safetensors_io import read_safetensors, write_safetensors  # noqa: E402

TESTVECTOR_ITERS = 4
TESTVECTOR_CELLS = (12, 16)  # grid rows, columns: the pair is (12·scale) × (16·scale) px, 192×256 for S, 96×128 fine


def testvector_images(scale: int = 16):
    """Deterministic smooth-textured pair: image2(x) = image1(A⁻¹(x − t)), small rotation + shift."""
    rng = np.random.default_rng(20240611)
    h, w = TESTVECTOR_CELLS[0] * scale, TESTVECTOR_CELLS[1] * scale
    big = np.zeros((h + 64, w + 64), np.float64)
    for octave in (4, 8, 16, 32):  # sum of bilinearly upsampled noise octaves
        gh, gw = (h + 64) // octave + 2, (w + 64) // octave + 2
        g = rng.standard_normal((gh, gw))
        ys = np.arange(h + 64) / octave
        xs = np.arange(w + 64) / octave
        y0, x0 = np.floor(ys).astype(int), np.floor(xs).astype(int)
        fy, fx = (ys - y0)[:, None], (xs - x0)[None, :]
        up = (g[y0][:, x0] * (1 - fy) * (1 - fx) + g[y0 + 1][:, x0] * fy * (1 - fx)
              + g[y0][:, x0 + 1] * (1 - fy) * fx + g[y0 + 1][:, x0 + 1] * fy * fx)
        big += up * (octave / 32.0) ** 0.5
    big = 128 + 45 * big / big.std()

    def sample(xq, yq):
        x0, y0 = np.floor(xq).astype(int), np.floor(yq).astype(int)
        fx, fy = xq - x0, yq - y0
        return (big[y0, x0] * (1 - fx) * (1 - fy) + big[y0, x0 + 1] * fx * (1 - fy)
                + big[y0 + 1, x0] * (1 - fx) * fy + big[y0 + 1, x0 + 1] * fx * fy)

    yy, xx = np.meshgrid(np.arange(h, dtype=np.float64), np.arange(w, dtype=np.float64), indexing="ij")
    im1 = sample(xx + 32, yy + 32)
    ang, t = np.deg2rad(2.0), (5.3, -3.6)  # image2 content at x2 = R (x1 − c) + c + t
    c = np.array([w / 2, h / 2])
    ca, sa = np.cos(ang), np.sin(ang)
    dx, dy = xx - c[0] - t[0], yy - c[1] - t[1]
    x1 = ca * dx + sa * dy + c[0]
    y1 = -sa * dx + ca * dy + c[1]
    im2 = sample(x1 + 32, y1 + 32)
    return np.clip(np.round(im1), 0, 255).astype(np.float32), np.clip(np.round(im2), 0, 255).astype(np.float32)


def weights_dict(model):
    return {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}


def export(model, out_dir: str, step: int, extra_meta: dict | None = None) -> tuple[str, str]:
    """Writes <name>.safetensors and <name>_testvector.safetensors (same weights) atomically."""
    cfg = model.cfg
    meta = {"format": "flowslam FlowGRU v1", "config": cfg.to_json(), "step": step}
    if extra_meta:
        meta.update(extra_meta)
    wpath = os.path.join(out_dir, f"{cfg.name}.safetensors")
    write_safetensors(wpath, weights_dict(model), meta)

    model.eval()
    im1, im2 = testvector_images(cfg.scale)
    with torch.no_grad():
        g1 = torch.from_numpy(im1)[None, None]
        g2 = torch.from_numpy(im2)[None, None]
        x1, x2 = fg.prepare_input(g1, cfg.downsample), fg.prepare_input(g2, cfg.downsample)
        trace = {}
        preds = model(x1, x2, iters=TESTVECTOR_ITERS, trace=trace)
        flow_grid, log_b_grid = preds[-1]
        flow, log_b, conf = model.full_resolution(flow_grid, log_b_grid)
        stop = model(x1, x2, stop_rule=True)
    t = {"input.image1": g1, "input.image2": g2, "input.x1": x1, "input.x2": x2,
         "enc.fmap1": trace["fmap1"], "enc.fmap2": trace["fmap2"], "enc.hidden0": trace["hidden0"],
         "enc.context": trace["context"], "corr.level0": trace["corr0"], "iter0.lookup": trace["lookup_iter0"],
         "iter0.hidden": trace["hidden_iter0"], "iter0.delta": trace["delta_iter0"], "iter0.log_b": trace["log_b_iter0"],
         "out.flow_grid": flow_grid, "out.log_b_grid": log_b_grid, "out.flow": flow, "out.log_b": log_b,
         "out.confidence": conf, "stop.iterations": torch.tensor([float(len(stop))]), "stop.flow_grid": stop[-1][0]}
    t = {k: v.detach().cpu().numpy() for k, v in t.items()}
    tmeta = {"format": "flowslam FlowGRU test vector v1", "config": cfg.to_json(), "step": step,
             "iterations": TESTVECTOR_ITERS, "weights": os.path.basename(wpath)}
    tpath = os.path.join(out_dir, f"{cfg.name}_testvector.safetensors")
    write_safetensors(tpath, t, tmeta)
    return wpath, tpath


def export_cascade_testvector(prior, model, out_dir: str, steps: tuple = (-1, -1)) -> str:
    """`<model>_cascade_testvector.safetensors`: prior → model (flowgru.cascade) on the test pair at the prior's
    scale, TESTVECTOR_ITERS fixed iterations each and once with the stop rule. Tensors: input.image1/2 (1,1,H,W),
    prior.flow_grid, out.flow_grid, out.log_b_grid, out.flow (full resolution), stop.prior_iterations,
    stop.iterations, stop.flow_grid; metadata: both weights' steps."""
    prior.eval()
    model.eval()
    im1, im2 = testvector_images(prior.cfg.scale)
    with torch.no_grad():
        g1, g2 = torch.from_numpy(im1)[None, None], torch.from_numpy(im2)[None, None]
        p, m = fg.cascade(prior, model, g1, g2, iters=TESTVECTOR_ITERS)
        flow = model.full_resolution(*m[-1])[0]
        ps, ms = fg.cascade(prior, model, g1, g2, stop_rule=True)
    t = {"input.image1": g1, "input.image2": g2, "prior.flow_grid": p[-1][0], "out.flow_grid": m[-1][0],
         "out.log_b_grid": m[-1][1], "out.flow": flow,
         "stop.prior_iterations": torch.tensor([float(len(ps))]), "stop.iterations": torch.tensor([float(len(ms))]),
         "stop.flow_grid": ms[-1][0]}
    t = {k: v.detach().cpu().numpy() for k, v in t.items()}
    meta = {"format": "flowslam FlowGRU cascade test vector v1", "prior_config": prior.cfg.to_json(),
            "config": model.cfg.to_json(), "iterations": TESTVECTOR_ITERS, "prior_step": steps[0], "step": steps[1]}
    path = os.path.join(out_dir, f"{model.cfg.name}_cascade_testvector.safetensors")
    write_safetensors(path, t, meta)
    return path


#: DROID's feature encoder as converted in the shared data (s_fine_droid's matcher), relative to the repository root
DEFAULT_DROID_FNET = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "data",
                                  "weights", "droid_encoders", "droid_fnet.safetensors")


def config_from(d: dict) -> fg.FlowGRUConfig:
    return fg.FlowGRUConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


def make_model(cfg: fg.FlowGRUConfig, droid_fnet: str = DEFAULT_DROID_FNET) -> fg.FlowGRU:
    """FlowGRU(cfg), with DROID's frozen feature encoder read from `droid_fnet` when cfg.matcher needs it."""
    if cfg.matcher != "droid_fnet":
        return fg.FlowGRU(cfg)
    from droid_fnet import load_droid_fnet
    return fg.FlowGRU(cfg, load_droid_fnet(droid_fnet))


def load_weights(path: str, droid_fnet: str = DEFAULT_DROID_FNET) -> fg.FlowGRU:
    tensors, meta = read_safetensors(path)
    model = make_model(config_from(__import__("json").loads(meta["config"])), droid_fnet)
    sd = model.state_dict()
    missing = set(sd) - set(tensors)
    if missing:
        raise ValueError(f"{path}: missing tensors {sorted(missing)}")
    model.load_state_dict({k: torch.from_numpy(tensors[k]) for k in sd})
    return model


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--state", default="models/flow/train_state.pt")
    ap.add_argument("--out-dir", default="models/flow")
    ap.add_argument("--check", action="store_true", help="reload the export and compare with the test vector")
    ap.add_argument("--cascade", nargs=2, metavar=("PRIOR", "WEIGHTS"),
                    help="instead: write WEIGHTS' cascade test vector (PRIOR's flow seeds WEIGHTS) into --out-dir")
    ap.add_argument("--retarget", nargs=2, metavar=("WEIGHTS", "CONFIG"),
                    help="instead: export WEIGHTS' tensors unchanged under config CONFIG (same tensor set, e.g. "
                         "s_fine weights as s_fine_droid: another matcher) into --out-dir, with its test vector; "
                         "with --prior P also its cascade test vector")
    ap.add_argument("--prior", default=None, help="with --retarget: the cascade's prior network")
    a = ap.parse_args()
    torch.set_num_threads(1)
    if a.retarget:
        src = load_weights(a.retarget[0])
        model = make_model(fg.CONFIGS[a.retarget[1]])
        model.load_state_dict(src.state_dict())
        src_step = int(read_safetensors(a.retarget[0])[1].get("step", -1))
        print("wrote", *export(model, a.out_dir, 0, {"weights_from": f"{a.retarget[0]} (step {src_step})"}))
        if a.prior:
            prior_step = int(read_safetensors(a.prior)[1].get("step", -1))
            print("wrote", export_cascade_testvector(load_weights(a.prior), model, a.out_dir, (prior_step, 0)))
        return
    if a.cascade:
        steps = tuple(int(read_safetensors(w)[1].get("step", -1)) for w in a.cascade)
        print("wrote", export_cascade_testvector(*(load_weights(w) for w in a.cascade), a.out_dir, steps))
        return
    st = torch.load(a.state, map_location="cpu")
    model = make_model(config_from(st["cfg"]))
    model.load_state_dict(st["model"])
    w, t = export(model, a.out_dir, st["step"])
    print("wrote", w, t)
    if a.check:
        m2 = load_weights(w)
        tv, _ = read_safetensors(t)
        with torch.no_grad():
            p = m2(torch.from_numpy(tv["input.x1"]), torch.from_numpy(tv["input.x2"]), iters=TESTVECTOR_ITERS)
        err = np.abs(p[-1][0].numpy() - tv["out.flow_grid"]).max()
        print("reload max |Δ flow_grid| =", err)


if __name__ == "__main__":
    main()

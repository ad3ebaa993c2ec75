# SPDX-License-Identifier: BSD-3-Clause
# PyTorch CPU timing of the same FlowGRU pair computation bench_flow times in C++ (same weights, threads, iterations).
"""Usage: /usr/bin/python3 tools/flowslam_flow/bench_flowgru_torch.py --weights W --iters N [--image1 A.pgm --image2 B.pgm]
       [--threads 1] [--repeat 20]

Times one frame pair with the source frame's features cached, exactly the work of bench_flow's
BM_FlowGRU_PairCached: encode the new frame, correlation volume + pyramid, N update iterations (no stop rule),
full-resolution upsampling of flow and confidence. Uses tools/training/flowgru.py (the reference definition) under
torch.no_grad(). Prints one JSON line. Images: 8-bit files read with PIL and converted to gray with ITU-R 601 luma
(as cv::COLOR_BGR2GRAY), or a deterministic random 640×480 pair.
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "training"))
import flowgru as fg  # noqa: E402
from export import load_weights  # noqa: E402


def gray(path):
    """An 8-bit binary PGM (P5), as bench_flow writes the frames it timed → (1, 1, H, W) float32."""
    with open(path, "rb") as f:
        data = f.read()
    fields, pos = [], 0
    while len(fields) < 4:  # magic, width, height, maxval; '#' comments skipped
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos)
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    if fields[0] != b"P5" or int(fields[3]) != 255:
        sys.exit(f"{path}: not an 8-bit binary PGM")
    w, h = int(fields[1]), int(fields[2])
    img = np.frombuffer(data, dtype=np.uint8, count=w * h, offset=pos + 1).reshape(h, w)
    return torch.from_numpy(img.astype(np.float32))[None, None]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights", required=True)
    ap.add_argument("--iters", type=int, required=True)
    ap.add_argument("--image1")
    ap.add_argument("--image2")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=20)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    model = load_weights(a.weights).eval()
    cfg = model.cfg
    if a.image1 and a.image2:
        g1, g2 = gray(a.image1), gray(a.image2)
    else:
        rng = np.random.default_rng(1)
        g1 = torch.from_numpy(rng.integers(0, 256, (1, 1, 480, 640)).astype(np.float32))
        g2 = torch.roll(g1, shifts=(3, 5), dims=(2, 3))
    with torch.no_grad():
        x1 = fg.prepare_input(g1, cfg.downsample)
        f1, h0, inp = model.encoder(x1)  # cached source frame

        def pair():
            x2 = fg.prepare_input(g2, cfg.downsample)
            f2, _, _ = model.encoder(x2)
            pyr = fg.corr_pyramid(f1, f2, cfg.levels)
            n, _, gh, gw = f1.shape
            coords0 = fg.coords_grid(n, gh, gw)
            coords1 = coords0.clone()
            h = h0
            log_b = None
            for _ in range(a.iters):
                corr = fg.corr_lookup(pyr, coords1, cfg.radius)
                h, delta, log_b = model.update(h, inp, corr, coords1 - coords0)
                coords1 = coords1 + delta
            return model.full_resolution(coords1 - coords0, log_b)

        for _ in range(3):
            flow, _, _ = pair()
        times = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            pair()
            times.append((time.perf_counter() - t0) * 1e3)
        stop = model(x1, fg.prepare_input(g2, cfg.downsample), stop_rule=True)
    print(json.dumps({"torch": torch.__version__, "threads": torch.get_num_threads(), "iterations": a.iters,
                      "ms_median": round(statistics.median(times), 3), "ms_min": round(min(times), 3),
                      "size": [int(g1.shape[3]), int(g1.shape[2])],
                      "mean_abs_flow_px": round(float(flow.abs().mean()), 4),
                      "stop_rule_iterations": len(stop),
                      "stop_rule_mean_abs_grid_flow_px": round(float(stop[-1][0].abs().mean()) * cfg.scale, 4)}))


if __name__ == "__main__":
    main()

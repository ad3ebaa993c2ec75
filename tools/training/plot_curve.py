# SPDX-License-Identifier: BSD-3-Clause
# Loss-curve PNG from train_log.csv with a minimal PNG writer (zlib + struct; no plotting library).
"""Usage: python3 tools/training/plot_curve.py [models/flow/train_log.csv] [models/flow/loss_curve.png]

Plot (x = step, linear; y = full-resolution px, linear, 0 at the bottom, grid line every 5 px):
  red = held-out EPE (K = training iterations), orange = held-out EPE with the stop rule,
  grey = zero-flow EPE, blue = EPE of the most confident quartile (q1), green = training-batch EPE.
"""
from __future__ import annotations

import csv
import struct
import sys
import zlib

import numpy as np


def write_png(path: str, rgb: np.ndarray) -> None:
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].astype(np.uint8).tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def line(img, x0, y0, x1, y1, col):
    n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
    for t in np.linspace(0, 1, n + 1):
        x, y = int(round(x0 + t * (x1 - x0))), int(round(y0 + t * (y1 - y0)))
        img[max(0, y - 1):y + 1, max(0, x - 1):x + 1] = col


def main():
    src = sys.argv[1] if len(sys.argv) > 1 else "models/flow/train_log.csv"
    dst = sys.argv[2] if len(sys.argv) > 2 else "models/flow/loss_curve.png"
    rows = list(csv.DictReader(open(src)))
    W, H, m = 800, 400, 30
    img = np.full((H, W, 3), 255, np.uint8)
    steps = np.array([float(r["step"]) for r in rows])
    series = [("zero_epe", (160, 160, 160)), ("train_epe", (40, 170, 40)), ("epe_stop", (255, 150, 0)),
              ("epe", (220, 30, 30)), ("epe_q1", (30, 60, 220))]
    ymax = max(float(r[k]) for r in rows for k, _ in series if r[k]) * 1.05
    xmax = max(steps.max(), 1.0)
    X = lambda s: m + (W - 2 * m) * s / xmax  # noqa: E731
    Y = lambda v: H - m - (H - 2 * m) * v / ymax  # noqa: E731
    for g in np.arange(0, ymax, 5.0):
        img[int(Y(g)), m:W - m] = (225, 225, 225)
    img[m:H - m, m] = 0
    img[H - m, m:W - m] = 0
    for key, col in series:
        pts = [(X(s), Y(float(r[key]))) for s, r in zip(steps, rows) if r[key]]
        for (a, b), (c, d) in zip(pts, pts[1:]):
            line(img, a, b, c, d, col)
    write_png(dst, img)
    print("wrote", dst)


if __name__ == "__main__":
    main()

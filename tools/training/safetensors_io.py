# SPDX-License-Identifier: BSD-3-Clause
# Minimal safetensors writer/reader (8-byte LE header length + JSON header + raw little-endian F32 data).
"""Our own safetensors implementation (format: huggingface.co/docs/safetensors, "Format").

File = u64 little-endian N, N bytes of UTF-8 JSON {name: {"dtype": "F32", "shape": [...],
"data_offsets": [begin, end]}, "__metadata__": {str: str}}, then the byte buffer; offsets are relative to
the start of the buffer. The header is padded with spaces to a multiple of 8 bytes. Tensors are written
in name order, C-contiguous (row-major), little-endian float32.
"""
from __future__ import annotations

import json
import os
import struct

import numpy as np


def write_safetensors(path: str, tensors: dict, metadata: dict | None = None) -> None:
    """Atomically writes `tensors` (name → array-like, stored as F32) to `path` (tmp file + rename)."""
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        a = np.ascontiguousarray(np.asarray(tensors[name], dtype="<f4"))
        b = a.tobytes(order="C")
        header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [offset, offset + len(b)]}
        blobs.append(b)
        offset += len(b)
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    h = json.dumps(header, separators=(",", ":")).encode("utf-8")
    h += b" " * ((8 - len(h) % 8) % 8)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for b in blobs:
            f.write(b)
    os.replace(tmp, path)


def read_safetensors(path: str, skip_dtypes: tuple = ()):
    """→ (dict name → np.ndarray float32, metadata dict). Validates sizes and offsets; tensors of a dtype in
    `skip_dtypes` (e.g. "U8", the test image of DROID's test vectors) are left out instead of refused."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 8:
        raise ValueError(f"{path}: truncated (no header length)")
    (n,) = struct.unpack("<Q", data[:8])
    if 8 + n > len(data):
        raise ValueError(f"{path}: header length {n} beyond end of file")
    header = json.loads(data[8:8 + n].decode("utf-8"))
    meta = header.pop("__metadata__", {})
    buf = data[8 + n:]
    out = {}
    for name, info in header.items():
        if info["dtype"] in skip_dtypes:
            continue
        if info["dtype"] != "F32":
            raise ValueError(f"{path}: tensor {name}: dtype {info['dtype']} (expected F32)")
        b, e = info["data_offsets"]
        count = int(np.prod(info["shape"])) if info["shape"] else 1
        if e > len(buf) or e - b != 4 * count:
            raise ValueError(f"{path}: tensor {name}: bad offsets {b}..{e} for shape {info['shape']}")
        out[name] = np.frombuffer(buf[b:e], dtype="<f4").reshape(info["shape"]).copy()
    return out, meta

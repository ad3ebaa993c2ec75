# SPDX-License-Identifier: BSD-3-Clause
# DROID-SLAM's feature encoder (BasicEncoder, instance norm, 128-d output at 1/8) in PyTorch, our own code, for
# the frozen matching features of the `s_fine_droid` configuration. The weights are read from DROID's released
# model as converted in ../shared/data/weights/droid_encoders/ (its README documents layers and input); they stay
# there and are never copied into the project.
"""DroidFnet: gray (N,1,H,W) prepared by flowgru.prepare_input (2·g/255 − 1) → (N,128,H/8,W/8), frozen.

The gray value is replicated into R, G, B and normalised with ImageNet's mean/std, as DROID's extract_features
does for RGB (the README's "Expected input"); the C++ twin is flowslam::nn::BasicEncoder (include/flowslam/nn/).
"""
from __future__ import annotations

import os
import sys

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from safetensors_io import read_safetensors  # noqa: E402

DROID_MEAN = (0.485, 0.456, 0.406)  #: DROID-SLAM droid_net.py, RGB
DROID_STD = (0.229, 0.224, 0.225)
IN_EPS = 1e-5  #: InstanceNorm2d default, no affine, no running statistics


def _in(x):
    return F.instance_norm(x, eps=IN_EPS)


class _Res(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride=stride, padding=1)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1)
        self.down = nn.Conv2d(cin, cout, 1, stride=stride) if stride != 1 else None

    def forward(self, x):
        y = F.relu(_in(self.conv1(x)))
        y = F.relu(_in(self.conv2(y)))
        return F.relu((x if self.down is None else _in(self.down(x))) + y)


class DroidFnet(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(3, 32, 7, stride=2, padding=3)
        self.layer1 = nn.Sequential(_Res(32, 32, 1), _Res(32, 32, 1))
        self.layer2 = nn.Sequential(_Res(32, 64, 2), _Res(64, 64, 1))
        self.layer3 = nn.Sequential(_Res(64, 128, 2), _Res(128, 128, 1))
        self.conv2 = nn.Conv2d(128, 128, 1)
        self.register_buffer("mean", torch.tensor(DROID_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(DROID_STD).view(1, 3, 1, 1))

    def forward_rgb(self, x):
        """x (N,3,H,W) already normalised → (N,128,H/8,W/8)."""
        y = F.relu(_in(self.conv1(x)))
        return self.conv2(self.layer3(self.layer2(self.layer1(y))))

    def forward(self, x_prepared):
        g = (x_prepared + 1.0) * 0.5  # back to g/255
        return self.forward_rgb((g.expand(-1, 3, -1, -1) - self.mean) / self.std)


def load_droid_fnet(path: str) -> DroidFnet:
    """Reads droid_fnet.safetensors (DROID's parameter names; layerK.B.downsample.0 → our `down`), frozen, eval."""
    tensors = {name.replace("downsample.0", "down"): t for name, t in read_safetensors(path)[0].items()}
    net = DroidFnet()
    own = net.state_dict()
    for key, t in tensors.items():
        if key not in own or tuple(own[key].shape) != tuple(t.shape):
            raise ValueError(f"{path}: tensor {key} {tuple(t.shape)} does not fit DroidFnet")
        own[key] = torch.from_numpy(t.copy())
    missing = [k for k in own if k not in tensors and k not in ("mean", "std")]
    if missing:
        raise ValueError(f"{path}: missing tensors {missing}")
    net.load_state_dict(own)
    for p in net.parameters():
        p.requires_grad_(False)
    return net.eval()

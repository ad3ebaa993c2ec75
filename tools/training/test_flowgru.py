# SPDX-License-Identifier: BSD-3-Clause
# Self-checks of the trainer's PyTorch code (ctest runs it; exit 77 = skipped when torch is absent).
"""The training-step lookup (`corr_lookup(..., sinks)`) against the reference grid_sample path: values and
the gradients reaching the features, over K iterations with queries inside, across and far outside the grid."""
import os
import sys

try:
    import torch
except ImportError:
    print("SKIP: python3-torch is not installed (scripts/install-deps.sh --training)")
    sys.exit(77)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import flowgru as fg  # noqa: E402
import torch.nn.functional as F  # noqa: E402


def run(fast: bool, f1, f2, coords, levels: int, radius: int, iters: int):
    f1 = f1.clone().requires_grad_(True)
    f2 = f2.clone().requires_grad_(True)
    pyr = fg.corr_pyramid(f1, f2, levels, f1.shape[1] ** 0.5)
    sinks = [{} for _ in pyr]
    total, outs = 0.0, []
    for k in range(iters):
        c = coords + 0.7 * k  # every iteration a different query, as the GRU moves coords1
        corr = fg.corr_lookup(pyr, c, radius, sinks if fast else None)
        outs.append(corr)
        w = torch.linspace(-1, 1, corr.numel()).reshape(corr.shape) * (k + 1)
        total = total + (corr * w).sum() + (corr ** 2).sum() * 0.01
    total.backward()
    return torch.cat(outs), f1.grad, f2.grad


def main() -> int:
    torch.manual_seed(3)
    n, d, h, w = 2, 8, 9, 11
    f1, f2 = torch.randn(n, d, h, w, dtype=torch.float64), torch.randn(n, d, h, w, dtype=torch.float64)
    coords = fg.coords_grid(n, h, w).double() + 4 * torch.randn(n, 2, h, w, dtype=torch.float64)
    coords[0, 0, 0, 0] = 1e4  # far outside: zeros
    coords[0, :, 1, 1] = torch.tensor([3.0, 4.0])  # integer query
    worst = 0.0
    for levels, radius in ((3, 3), (4, 3), (2, 1)):
        ref = run(False, f1, f2, coords, levels, radius, 4)
        got = run(True, f1, f2, coords, levels, radius, 4)
        for name, a, b in zip(("lookup", "grad f1", "grad f2"), ref, got):
            err = (a - b).abs().max().item()
            worst = max(worst, err)
            print(f"levels {levels} radius {radius}: {name} max abs diff {err:.2e}")
    if worst > 1e-9:
        print(f"FAIL: the training lookup differs from grid_sample by {worst:.2e}")
        return 1
    print("the training lookup equals grid_sample's (values and feature gradients)")
    return check_confidence_fit() or check_droid_fnet()


def check_confidence_fit() -> int:
    """train_confidence.py: its readout reproduces the network's own confidence from the captured head features, and
    its ranking AUC matches hand-computed values (ties ½)."""
    import train_confidence as tc
    torch.manual_seed(5)
    model = fg.FlowGRU(fg.CONFIGS["s"]).eval()
    captured = {}
    model.update.head1.register_forward_hook(lambda m, i, o: captured.__setitem__("h1", o))
    x1, x2 = torch.rand(1, 1, 48, 64) * 2 - 1, torch.rand(1, 1, 48, 64) * 2 - 1
    with torch.no_grad():
        _, lb = model(x1, x2, iters=3)[-1]
        want = fg.confidence_from_logb(fg.upsample(lb, 8))
        got = tc.readout(F.relu(captured["h1"]), model.update.head2.weight[2:4], model.update.head2.bias[2:4])
    diff = (want - got).abs().max().item()
    t = torch.tensor
    aucs = (tc.ranking_auc(t([3.0, 2.0]), t([1.0])), tc.ranking_auc(t([1.0]), t([2.0, 3.0])),
            tc.ranking_auc(t([1.0, 2.0]), t([1.0])), tc.ranking_auc(t([0.5, 0.4, 0.9]), t([0.3, 0.6])))
    want_aucs = (1.0, 0.0, 0.75, 4 / 6)  # the last: 0.5, 0.4 and 0.9 above 0.3, 0.9 above 0.6: 4 of 6 pairs
    corners = tc.corner_mask(torch.rand(1, 1, 80, 100), 30)
    print(f"confidence fit: readout vs network max abs diff {diff:.2e}; AUCs {aucs}; {int(corners.sum())} corners")
    if diff > 1e-6 or any(abs(a - b) > 1e-12 for a, b in zip(aucs, want_aucs)) or int(corners.sum()) != 30 \
            or corners[:4].any() or corners[:, -4:].any():
        print("FAIL: train_confidence.py's readout, AUC or corner selection is wrong")
        return 1
    return 0


def check_droid_fnet() -> int:
    """droid_fnet.DroidFnet against DROID's test vector (output and stages, ≤ 1e-4; the data README's tolerance)."""
    from export import DEFAULT_DROID_FNET
    from droid_fnet import load_droid_fnet
    from safetensors_io import read_safetensors
    vec_path = os.path.join(os.path.dirname(DEFAULT_DROID_FNET), "droid_fnet_testvector.safetensors")
    if not os.path.exists(DEFAULT_DROID_FNET) or not os.path.exists(vec_path):
        print(f"skipped the DroidFnet check: {os.path.dirname(DEFAULT_DROID_FNET)} is absent")
        return 0
    net = load_droid_fnet(DEFAULT_DROID_FNET)
    vec, _ = read_safetensors(vec_path, skip_dtypes=("U8",))
    with torch.no_grad():
        x = torch.from_numpy(vec["input"])
        stem = F.relu(F.instance_norm(net.conv1(x), eps=1e-5))
        l1 = net.layer1(stem)
        l2 = net.layer2(l1)
        l3 = net.layer3(l2)
        got = {"intermediate.stem": stem, "intermediate.layer1": l1, "intermediate.layer2": l2,
               "intermediate.layer3": l3, "output": net.conv2(l3)}
        # the gray path: a gray image replicated into R, G, B equals the RGB path on that image
        g = torch.from_numpy(vec["input"][:, 1:2] * 0.224 + 0.456)  # G channel back to g/255
        gray_ok = (net(2 * g - 1) - net.forward_rgb((g.expand(-1, 3, -1, -1) - net.mean) / net.std)).abs().max().item()
    worst = max((got[k] - torch.from_numpy(vec[k])).abs().max().item() for k in got)
    print(f"DroidFnet vs DROID's test vector: max abs diff {worst:.2e}; gray path {gray_ok:.2e}")
    if worst > 1e-4 or gray_ok > 1e-5:
        print("FAIL: DroidFnet does not reproduce DROID's encoder")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

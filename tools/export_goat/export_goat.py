#!/usr/bin/env python3
"""Export a GOAT_T checkpoint to ONNX for `goat-occgen flip --model goat.onnx`.

    python3 tools/export_goat/export_goat.py --goat PATH/TO/GOAT --checkpoint best.pth --out goat.onnx

PATH/TO/GOAT is a checkout of github.com/Magicboomliu/GOAT (tested at ebd777e); it is imported,
never edited. The network is built as GOAT's trainer builds it (`GOAT_T(radius=3, num_levels=4,
sample_points=4, dropout=0, refine_type='g', up_scale=3)`), the checkpoint (`{'epoch',
'state_dict', 'best_EPE'}` with DDP `module.` prefixes, or a bare state dict) is loaded strictly,
and three runtime patches make the graph correct at every size (docs/models.md, GOAT export):

1. `PABV2.forward` (PAMBlock.py:40) computes `int(w // 3)` and builds its band mask with
   `torch.tril/triu(x, ±k)`: the Python int is baked into the graph, so a dynamic-size export
   "succeeds" and is then off by 8-49 px at any other width. The patch builds the band from
   `torch.arange` with the width taken from the tensor's shape.
2. `DisparityOcclusionRegression.forward` (pam_estimation.py:46) computes `scale = h_origin // h`
   as a traced tensor, which `F.interpolate(scale_factor=1/scale)` cannot take; GOAT's features
   are always at 1/8, so the patch uses the Python float 1/8.
3. `single_head_split_window_attention` (transformer.py:77) shifts windows with `torch.roll` by
   shape-derived amounts, which the exporter cannot express; the patch rolls by slice + concat.

The export has dynamic height and width (legacy TorchScript exporter, opset 17) and is then
verified against PyTorch at sizes other than the trace size: the 99th percentile of the disparity
difference must be below 0.01 px (percentiles, not the maximum: one pixel can flip at a hard
`<= 0` threshold inside the model). Finally the goat-occgen spec (ImageNet normalisation, sizes a
multiple of 16 up to 1280, outputs `disparity` and `occlusion`) is written into the file's
metadata, so `goat-occgen flip --model goat.onnx` needs no other flag.

`--random-weights` exports an untrained network (no checkpoint): the way to check the export
itself when no trained weights are at hand.
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import goat_spec  # noqa: E402

GOAT_MODULES = [
    "goat/models/networks/Methods/GOAT_T.py",
    "goat/models/networks/Attention/PAMBlock.py",
    "goat/models/networks/Estimation/pam_estimation.py",
    "goat/models/networks/Aggregation/transformer.py",
]


class ExportError(Exception):
    """A user-facing error: printed without a traceback, exit status 2."""


def parse_size(text, what):
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ExportError(f"{what}: expected HEIGHTxWIDTH, got {text!r}")
    for name, v in (("height", h), ("width", w)):
        if v <= 0 or v % 16:
            raise ExportError(
                f"{what} {text}: {name} {v} is not a positive multiple of 16 "
                "(GOAT splits its 1/8 features into 2x2 windows)"
            )
        if v > goat_spec.MAX_SIDE:
            raise ExportError(
                f"{what} {text}: {name} {v} is above {goat_spec.MAX_SIDE} "
                "(GOAT's relative position embedding covers 160 cells at 1/8)"
            )
    return h, w


def import_goat(checkout):
    sys.path.insert(0, os.path.abspath(checkout))
    try:
        from goat.models.networks.Methods import GOAT_T as goat_t_module
        from goat.models.networks.Attention import PAMBlock
        from goat.models.networks.Estimation import pam_estimation
        from goat.models.networks.Aggregation import transformer
    except ImportError as e:
        raise ExportError(f"{checkout}: importing GOAT failed: {e} (install its requirements)")
    return goat_t_module, PAMBlock, pam_estimation, transformer


PATCHES = ("band", "scale", "roll")


def apply_patches(torch, F, PAMBlock, pam_estimation, transformer, skip=()):
    """The three runtime patches (module attributes only; the checkout is not touched).

    `skip` leaves some out: a diagnostic that shows what each one is for.
    """

    def band(w, device, upper):
        # tril(x, -k) keeps i - j >= k; x - tril(x, -k) keeps i - j < k (and the mirror for triu),
        # with k = w // 3 computed from the traced width rather than baked in as an int.
        idx = torch.arange(w, device=device)
        k = w // 3
        diff = idx.view(-1, 1) - idx.view(1, -1)
        keep = (-diff < k) if upper else (diff < k)
        return keep.float()

    def pabv2_forward(self, x_left, x_right, cost):
        b, c, h, w = x_left.shape
        q = self.query(x_left).permute(0, 2, 3, 1).contiguous()
        k = self.key(x_right).permute(0, 2, 1, 3).contiguous()
        r2l = torch.matmul(q, k) / c
        r2l = r2l * band(w, r2l.device, upper=False)
        r2l = torch.tril(r2l) + cost[0]
        q = self.query(x_right).permute(0, 2, 3, 1).contiguous()
        k = self.key(x_left).permute(0, 2, 1, 3).contiguous()
        l2r = torch.matmul(q, k) / c
        l2r = l2r * band(w, l2r.device, upper=True)
        l2r = torch.triu(l2r) + cost[1]
        return x_left + x_left, x_right + x_right, (r2l, l2r)

    if "band" not in skip:
        PAMBlock.PABV2.forward = pabv2_forward

    original_regression = pam_estimation.DisparityOcclusionRegression.forward

    def regression_forward(self, cross_attention, left_img):
        # Identical to GOAT's forward except that the 1/8 scale is a Python float.
        l2r, r2l = cross_attention
        left_small = F.interpolate(left_img, scale_factor=0.125, mode="bilinear", align_corners=False)
        l2r = torch.tril(l2r)
        l2r = (l2r <= 0).float() * -10.0 + l2r
        l2r = torch.clamp(l2r, min=-15, max=15)
        l2r = torch.tril(torch.exp(l2r))
        att_l2r = l2r / (l2r.sum(-1, keepdim=True) + 1e-8)
        r2l = torch.triu(r2l)
        r2l = (r2l <= 0).float() * -10.0 + r2l
        r2l = torch.clamp(r2l, min=-15, max=15)
        r2l = torch.triu(torch.exp(r2l))
        att_r2l = r2l / (r2l.sum(-1, keepdim=True) + 1e-8)
        valid_mask_left = torch.sum(att_r2l, -2).unsqueeze(1)
        occlusion = self.occluded_regress(torch.cat((valid_mask_left, left_small), dim=1))
        disp = pam_estimation.regress_disp(att_l2r)
        return disp, occlusion

    regression_forward.original = original_regression
    if "scale" not in skip:
        pam_estimation.DisparityOcclusionRegression.forward = regression_forward

    split_feature, merge_splits = transformer.split_feature, transformer.merge_splits

    def roll(x, shift_h, shift_w):
        # torch.roll(x, (shift_h, shift_w), dims=(1, 2)) for shifts in (-size, size).
        h, w = x.shape[1], x.shape[2]
        sh, sw = shift_h % h, shift_w % w
        x = torch.cat((x[:, h - sh:], x[:, : h - sh]), dim=1)
        return torch.cat((x[:, :, w - sw:], x[:, :, : w - sw]), dim=2)

    def window_attention(q, k, v, num_splits=1, with_shift=False, h=None, w=None, attn_mask=None):
        b, _, c = q.size()
        b_new = b * num_splits * num_splits
        window_size_h = h // num_splits
        window_size_w = w // num_splits
        q = q.view(b, h, w, c)
        k = k.view(b, h, w, c)
        v = v.view(b, h, w, c)
        scale_factor = c**0.5
        if with_shift:
            shift_size_h = window_size_h // 2
            shift_size_w = window_size_w // 2
            q = roll(q, -shift_size_h, -shift_size_w)
            k = roll(k, -shift_size_h, -shift_size_w)
            v = roll(v, -shift_size_h, -shift_size_w)
        q = split_feature(q, num_splits=num_splits, channel_last=True)
        k = split_feature(k, num_splits=num_splits, channel_last=True)
        v = split_feature(v, num_splits=num_splits, channel_last=True)
        scores = torch.matmul(q.view(b_new, -1, c), k.view(b_new, -1, c).permute(0, 2, 1)) / scale_factor
        if with_shift:
            scores = scores + attn_mask.repeat(b, 1, 1)
        attn = torch.softmax(scores, dim=-1)
        out = torch.matmul(attn, v.view(b_new, -1, c))
        out = merge_splits(out.view(b_new, h // num_splits, w // num_splits, c), num_splits=num_splits, channel_last=True)
        if with_shift:
            out = roll(out, shift_size_h, shift_size_w)
        return out.view(b, -1, c)

    if "roll" not in skip:
        transformer.single_head_split_window_attention = window_attention


def load_checkpoint(torch, net, path):
    try:
        data = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unreadable file is the user's to fix
        raise ExportError(f"{path}: cannot read the checkpoint: {e}")
    state = data.get("state_dict", data) if isinstance(data, dict) else None
    if not isinstance(state, dict):
        raise ExportError(f"{path}: expected a dict with 'state_dict' (GOAT's trainer) or a state dict")
    state = {(k[len("module."):] if k.startswith("module.") else k): v for k, v in state.items()}
    want = net.state_dict()
    missing = sorted(set(want) - set(state))
    unexpected = sorted(set(state) - set(want))
    mismatched = sorted(k for k in set(want) & set(state) if tuple(want[k].shape) != tuple(state[k].shape))
    if missing or unexpected or mismatched:
        parts = []
        for name, keys in (("missing", missing), ("unexpected", unexpected), ("wrong shape", mismatched)):
            if keys:
                more = f" (+{len(keys) - 5} more)" if len(keys) > 5 else ""
                parts.append(f"{len(keys)} {name}: {', '.join(keys[:5])}{more}")
        raise ExportError(f"{path}: checkpoint keys do not match GOAT_T: " + "; ".join(parts))
    net.load_state_dict(state, strict=True)
    epoch = data.get("epoch") if isinstance(data, dict) else None
    return epoch


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--goat", required=True, help="path to a GOAT checkout (imported, never edited)")
    ap.add_argument("--checkpoint", help="GOAT_T checkpoint (.pth/.tar)")
    ap.add_argument("--random-weights", action="store_true", help="export an untrained network (checks the export itself)")
    ap.add_argument("--out", required=True, help="output .onnx")
    ap.add_argument("--iters", type=int, default=12, help="refinement iterations baked into the graph (GOAT: 12)")
    ap.add_argument("--trace-size", default="320x640", help="HxW the graph is traced at (multiples of 16)")
    ap.add_argument("--verify-sizes", default="256x512,384x1248", help="HxW sizes to verify at, other than the trace size")
    ap.add_argument("--opset", type=int, default=17)
    ap.add_argument("--p99-tolerance", type=float, default=0.01,
                    help="largest accepted 99th percentile of |ONNX - PyTorch| disparity, px")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-patch", action="append", default=[], choices=PATCHES,
                    help="diagnostic: leave a runtime patch out (the verification then shows why it exists)")
    args = ap.parse_args()
    try:
        run(args)
    except ExportError as e:
        print(f"export_goat: error: {e}", file=sys.stderr)
        sys.exit(2)


def run(args):
    if bool(args.checkpoint) == bool(args.random_weights):
        raise ExportError("give --checkpoint FILE, or --random-weights to check the export without one")
    trace = parse_size(args.trace_size, "--trace-size")
    verify = [parse_size(s, "--verify-sizes") for s in args.verify_sizes.split(",") if s]
    if trace in verify:
        raise ExportError(f"--verify-sizes must differ from the trace size {args.trace_size}: a trace-size check proves nothing")
    if args.iters < 1:
        raise ExportError(f"--iters must be at least 1, got {args.iters}")

    missing = [m for m in GOAT_MODULES if not os.path.isfile(os.path.join(args.goat, m))]
    if missing:
        raise ExportError(
            f"{args.goat} is not a GOAT checkout (github.com/Magicboomliu/GOAT): missing "
            + ", ".join(missing)
        )
    try:
        import numpy as np
        import onnx
        import onnxruntime as ort
        import torch
        import torch.nn.functional as F
    except ImportError as e:
        raise ExportError(f"{e.name} is not installed: python3 -m pip install -r {HERE}/requirements.txt")

    goat_t_module, PAMBlock, pam_estimation, transformer = import_goat(args.goat)
    apply_patches(torch, F, PAMBlock, pam_estimation, transformer, skip=args.skip_patch)
    torch.manual_seed(args.seed)
    net = goat_t_module.GOAT_T(radius=3, num_levels=4, sample_points=4, dropout=0, refine_type="g", up_scale=3)
    origin = "random weights"
    if args.checkpoint:
        epoch = load_checkpoint(torch, net, args.checkpoint)
        origin = f"{args.checkpoint} (epoch {epoch})"
    net.eval()

    class Export(torch.nn.Module):
        def __init__(self, net, iters):
            super().__init__()
            self.net, self.iters = net, iters

        def forward(self, left, right):
            _, disparity, occlusion = self.net(left, right, iters=self.iters, test_mode=True)
            return disparity, occlusion

    wrapper = Export(net, args.iters).eval()
    gen = torch.Generator().manual_seed(args.seed)
    sample = lambda h, w: torch.randn(1, 3, h, w, generator=gen)  # noqa: E731 - normalised images
    tmp = args.out + ".tmp"
    t = time.time()
    with torch.no_grad():
        torch.onnx.export(
            wrapper,
            (sample(*trace), sample(*trace)),
            tmp,
            input_names=["left", "right"],
            output_names=["disparity", "occlusion"],
            dynamic_axes={n: {2: "H", 3: "W"} for n in ("left", "right", "disparity", "occlusion")},
            opset_version=args.opset,
            dynamo=False,
        )
    print(f"export_goat: traced at {trace[0]}x{trace[1]} in {time.time() - t:.1f} s ({origin})")

    opts = ort.SessionOptions()
    session = ort.InferenceSession(tmp, opts, providers=["CPUExecutionProvider"])
    worst = 0.0
    for h, w in verify:
        left, right = sample(h, w), sample(h, w)
        with torch.no_grad():
            want_d, want_o = (x.numpy() for x in wrapper(left, right))
        got_d, got_o = session.run(None, {"left": left.numpy(), "right": right.numpy()})
        diff = np.abs(got_d - want_d)
        p50, p99, mx = np.percentile(diff, 50), np.percentile(diff, 99), diff.max()
        odiff = np.percentile(np.abs(got_o - want_o), 99)
        print(
            f"export_goat: {h}x{w}: |ONNX - PyTorch| disparity p50 {p50:.2e} p99 {p99:.2e} max {mx:.2e} px; "
            f"occlusion p99 {odiff:.2e}; disparity range {want_d.min():.2f}..{want_d.max():.2f}"
        )
        worst = max(worst, p99)
        if got_d.shape != want_d.shape:
            raise ExportError(f"{h}x{w}: ONNX output {got_d.shape} but PyTorch {want_d.shape}")
    if worst >= args.p99_tolerance:
        os.remove(tmp)
        raise ExportError(
            f"verification failed: p99 disparity difference {worst:.3g} px >= {args.p99_tolerance} px"
        )

    model = onnx.load(tmp)
    goat_spec.stamp(model, goat_spec.goat_spec(iters=args.iters))
    onnx.save(model, tmp)
    os.replace(tmp, args.out)
    print(f"export_goat: wrote {args.out} ({os.path.getsize(args.out) / 1e6:.1f} MB, {len(model.graph.node)} nodes, spec in metadata)")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""A plain NumPy transcription of ETH3D's two-view evaluation (`ETH3D/two-view-evaluation`,
`src/main.cc`, `ComputeMetrics`), which crates/goat-cli/tests/it/eval_conformance.rs runs beside `goat-eval disp
--benchmark eth3d` on the same files and compares value by value.

The rules, as main.cc states them: a pixel has ground truth where the ground truth is finite
(and, for the non-occluded region, the mask is 255); it is estimated where the estimate is
finite and within [-W, W]; error = est - gt in float32; avgerr = sum |e| (float64, in pixel
order) / n; rms = sqrtf(sum e*e (each square in float32, summed in float64) / n); bad-t =
#(|e| > t) / n over estimated pixels; coverage = n / #ground truth (exactly 1 when equal);
aQ = sorted(|e|)[floor(float32(n) * float32(Q))]; with no estimated pixel bad = 1 and the
errors are infinite.

    python3 tools/reference/eth3d_eval.py PRED.pfm GT.pfm [MASK.png]   # prints JSON
"""
import json
import sys

import numpy as np
from PIL import Image


def read_pfm(path):
    with open(path, "rb") as f:
        assert f.readline().strip() == b"Pf"
        line = f.readline()
        while line.startswith(b"#"):
            line = f.readline()
        w, h = (int(v) for v in line.split())
        scale = float(f.readline())
        data = np.fromfile(f, "<f4" if scale < 0 else ">f4", count=w * h).reshape(h, w)
    return np.flipud(data).astype(np.float32)


def metrics(rec, gt, mask, limit_to_nocc):
    w = np.float32(gt.shape[1])
    has_gt = np.isfinite(gt)
    if limit_to_nocc:
        has_gt &= mask == 255
    est = has_gt & np.isfinite(rec) & ~(rec > w) & ~(rec < -w)
    n_gt = int(has_gt.sum())
    err = (rec[est] - gt[est]).astype(np.float32)  # row-major order, as the C++ loop
    a = np.abs(err)
    n = int(a.size)
    coverage = 1.0 if n == n_gt else n / n_gt
    if n == 0:
        inf = float("inf")
        return {"coverage": coverage, "bad": [1.0] * 4, "avgerr": inf, "rms": inf,
                "quantiles": [inf] * 4}
    abs_sum = float(np.cumsum(a.astype(np.float64))[-1])  # sequential, as the C++ loop
    sq_sum = float(np.cumsum((err * err).astype(np.float64))[-1])
    s = np.sort(a)
    q = [float(s[int(np.floor(np.float32(n) * np.float32(p)))]) for p in (0.5, 0.9, 0.95, 0.99)]
    return {
        "coverage": coverage,
        "bad": [int((a > t).sum()) / n for t in (0.5, 1.0, 2.0, 4.0)],
        "avgerr": abs_sum / n,
        "rms": float(np.sqrt(np.float32(sq_sum / n))),
        "quantiles": q,
    }


def main():
    rec, gt = read_pfm(sys.argv[1]), read_pfm(sys.argv[2])
    mask = np.array(Image.open(sys.argv[3]).convert("L")) if len(sys.argv) > 3 else None
    out = {"all": metrics(rec, gt, mask, False)}
    if mask is not None:
        out["noc"] = metrics(rec, gt, mask, True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Independent derivation of the KITTI 2015 devkit's D1 numbers for a (estimate, ground truth)
pair, used to state the expected values in crates/goat-cli/tests/it/eval_conformance.rs.

It follows the devkit's definitions (devkit_scene_flow `evaluate_scene_flow.cpp`
disparityErrorsOutlier, `io_disp.h` readDisparityMap and interpolateBackground), written out
here in plain Python loops with float32 arithmetic:
- read: uint16 PNG, 0 -> invalid (-1), else v / 256 (float32);
- interpolateBackground on the estimate: per row, a run of invalid pixels strictly inside the
  row takes min(left neighbour, right neighbour); then the row is extrapolated left and right from
  its first/last valid pixel; then each column up and down;
- for every pixel with valid ground truth: outlier iff |gt - est_ipol| > 3 and
  |gt - est_ipol| / |gt| > 0.05; background = object map 0 (no object map: every pixel);
  "result" counts only pixels where the original estimate was valid.

    python3 tools/reference/kitti2015_d1.py disp_est.png disp_gt.png
"""
import sys

import numpy as np
from PIL import Image


def read(path):
    v = np.array(Image.open(path)).astype(np.float32)
    return np.where(v == 0, np.float32(-1), v / np.float32(256))


def interpolate_background(d):
    d = d.copy()
    h, w = d.shape
    for v in range(h):
        row = d[v]
        count = 0
        for u in range(w):
            if row[u] >= 0:
                if count >= 1:
                    u1, u2 = u - count, u - 1
                    if u1 > 0 and u2 < w - 1:
                        row[u1:u2 + 1] = min(row[u1 - 1], row[u2 + 1])
                count = 0
            else:
                count += 1
        valid = np.nonzero(row >= 0)[0]
        if len(valid):
            row[:valid[0]] = row[valid[0]]
            row[valid[-1] + 1:] = row[valid[-1]]
    for u in range(w):
        col = d[:, u]
        valid = np.nonzero(col >= 0)[0]
        if len(valid):
            col[:valid[0]] = col[valid[0]]
            col[valid[-1] + 1:] = col[valid[-1]]
    return d


def main():
    est, gt = read(sys.argv[1]), read(sys.argv[2])
    ipol = interpolate_background(est)
    valid = gt >= 0
    err = np.abs(gt - ipol)
    outlier = (err > np.float32(3)) & (err / np.abs(gt) > np.float32(0.05))
    n = int(valid.sum())
    e = int((outlier & valid).sum())
    res = valid & (est >= 0)
    nr = int(res.sum())
    er = int((outlier & res).sum())
    print(f"all: {e} outliers of {n} pixels = {100.0 * e / n:.4f} %")
    print(f"all (result): {er} of {nr} = {100.0 * er / nr:.4f} %, density {nr / n:.6f}")


if __name__ == "__main__":
    main()

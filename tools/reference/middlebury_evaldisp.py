#!/usr/bin/env python3
"""Independent derivation of MiddEval3 `evaldisp` numbers, used to state the expected values in
crates/goat-cli/tests/it/eval_conformance.rs. It follows evaldisp.cpp's definitions (MiddEval3 SDK): GT inf
skipped; prediction upsampled by an integer factor with nearest lookup and multiplied by it; a
prediction is valid if finite and <= 1000 * maxdisp * scale, then clipped to [0, maxdisp * scale]
and optionally rounded; with a mask only 255 is evaluated; bad = err > thresh over valid
predictions; invalid counted; avgErr = sum err / (n - invalid); float32 arithmetic.

The prediction evaluated is built from the ground truth so the test can rebuild it exactly:
row y takes ground-truth row y - 1 (row 0 is a hole), and pixels that mask0nocc marks occluded
(128) are holes (inf).

    python3 tools/reference/middlebury_evaldisp.py ../shared/data/middlebury2014/Motorcycle-Q
"""
import pathlib
import sys

import numpy as np
from PIL import Image

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "pyutil"))
from pfm import read_pfm  # noqa: E402


def evaldisp(disp, gt, mask, thresh, maxdisp):
    scale = gt.shape[1] // disp.shape[1]
    n = bad = invalid = 0
    serr = np.float32(0)
    errs = []
    for y in range(gt.shape[0]):
        for x in range(gt.shape[1]):
            g = gt[y, x]
            if np.isinf(g):
                continue
            d = np.float32(scale) * disp[y // scale, x // scale]
            maxd = np.float32(scale * maxdisp)
            valid = (not np.isinf(d)) and d <= maxd * 1000
            if valid:
                d = max(np.float32(0), min(maxd, d))
            if mask is not None and mask[y, x] != 255:
                continue
            n += 1
            if valid:
                err = abs(d - g)
                errs.append(err)
                if err > thresh:
                    bad += 1
            else:
                invalid += 1
    errs = np.array(errs, dtype=np.float64)
    print(f"n {n} bad {bad} invalid {invalid} avgErr {errs.sum() / (n - invalid):.6f} "
          f"rms {np.sqrt((errs ** 2).mean()):.6f}")


def main():
    d = sys.argv[1]
    gt = read_pfm(f"{d}/disp0GT.pfm").astype(np.float32)
    mask = np.array(Image.open(f"{d}/mask0nocc.png"))
    pred = np.full_like(gt, np.inf)
    pred[1:] = gt[:-1]
    pred[mask == 128] = np.inf
    for name, m in (("all", None), ("nonocc", mask)):
        print(name, end=": ")
        evaldisp(pred, gt, m, np.float32(2.0), 70)


if __name__ == "__main__":
    main()

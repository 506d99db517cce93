"""GOAT's Middlebury downsampling recipe, transcribed in NumPy, checked against goat-data's output.

GOAT (Magicboomliu/GOAT@ebd777e, goat/utils/core/make_mid.py) makes half-size Middlebury with
    F.interpolate(img, scale_factor=1/2, mode='bilinear', align_corners=False)
    F.interpolate(disp, scale_factor=1/2, mode='nearest') * 0.5, then NaN and inf set to 0.
PyTorch's definition of those (docs/goat.md, "Middlebury at GOAT's resolutions"): the output is
floor(n * s) pixels; bilinear output pixel i samples source coordinate (i + 0.5) / s - 0.5,
clamped at 0, between floor() and floor() + 1 (clamped to the last pixel); nearest samples
floor(i / s). The recipe keeps float images; goat-data writes 8-bit PNGs rounded to nearest,
ties to even (np.rint), which this script applies too.

Usage: goat_make_mid.py SOURCE_SCENE_DIR K OUT_SCENE_DIR
Compares OUT/im0.png, im1.png (and im1E/im1L when the source has them) and disp0.pfm, disp1.pfm
with the recipe applied to SOURCE's files; prints one line per file and exits 1 on a mismatch.
"""

import os
import re
import sys

import numpy as np
from PIL import Image


def read_pfm(path):
    with open(path, "rb") as f:
        kind = f.readline().strip()
        dims = f.readline().decode()
        while dims.startswith("#"):
            dims = f.readline().decode()
        w, h = map(int, re.findall(r"\d+", dims))
        scale = float(f.readline().strip())
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    channels = 3 if kind == b"PF" else 1
    data = data[: w * h * channels].reshape(h, w, channels)[..., 0]
    return np.flipud(data).astype(np.float32)


def bilinear(img, k):
    """img: float32 [H, W, C]; PyTorch bilinear, align_corners=False, scale_factor=1/k."""
    h, w = img.shape[:2]
    oh, ow = h // k, w // k

    def taps(n_out, n_in):
        src = np.maximum((np.arange(n_out, dtype=np.float32) + np.float32(0.5)) * np.float32(k) - np.float32(0.5), 0)
        i0 = np.minimum(np.floor(src).astype(np.int64), n_in - 1)
        i1 = np.minimum(i0 + 1, n_in - 1)
        l1 = (src - i0).astype(np.float32)
        return i0, i1, l1, (np.float32(1) - l1)

    y0, y1, hy1, hy0 = taps(oh, h)
    x0, x1, wx1, wx0 = taps(ow, w)
    wx0, wx1 = wx0[None, :, None], wx1[None, :, None]
    top = wx0 * img[y0][:, x0] + wx1 * img[y0][:, x1]
    bottom = wx0 * img[y1][:, x0] + wx1 * img[y1][:, x1]
    return hy0[:, None, None] * top + hy1[:, None, None] * bottom


def nearest(d, k):
    h, w = d.shape
    oh, ow = h // k, w // k
    ys = np.minimum(np.arange(oh) * k, h - 1)
    xs = np.minimum(np.arange(ow) * k, w - 1)
    out = d[ys][:, xs] * np.float32(1.0 / k)
    out[~np.isfinite(out)] = 0
    return out


def main():
    src, k, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    bad = 0
    checked = 0
    for name in ["im0.png", "im1.png", "im1E.png", "im1L.png"]:
        if not os.path.exists(os.path.join(src, name)):
            continue
        img = np.array(Image.open(os.path.join(src, name)).convert("RGB")).astype(np.float32)
        want_f = bilinear(img, k)
        want = np.clip(np.rint(want_f), 0, 255).astype(np.uint8)
        got = np.array(Image.open(os.path.join(out, name)).convert("RGB"))
        diff = int(np.count_nonzero(want != got)) if want.shape == got.shape else -1
        float_err = float(np.abs(got.astype(np.float32) - want_f).max()) if diff >= 0 else -1
        print(f"{name}: {got.shape} differing {diff} of {want.size} values, max |png - recipe float| {float_err:.3f}")
        bad += diff != 0
        checked += 1
    for src_name, name in [("disp0.pfm", "disp0.pfm"), ("disp1.pfm", "disp1.pfm")]:
        if not os.path.exists(os.path.join(src, src_name)):
            continue
        want = nearest(read_pfm(os.path.join(src, src_name)), k)
        got = read_pfm(os.path.join(out, name))
        diff = int(np.count_nonzero(want != got)) if want.shape == got.shape else -1
        print(f"{name}: {got.shape} differing {diff} of {want.size} values")
        bad += diff != 0
        checked += 1
    print(f"checked {checked} files, {bad} mismatched")
    sys.exit(1 if bad or checked == 0 else 0)


if __name__ == "__main__":
    main()

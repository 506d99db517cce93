#!/usr/bin/env python3
"""Baseline for `cargo bench --bench augment`: GOAT's augmentation chain written the way the
Python augmentors GOAT borrowed from do it (CREStereo/RAFT-Stereo style: PIL ImageEnhance for
brightness and contrast, a gamma table, cv2.warpAffine for the right image's vertical shift,
numpy flips, mean-colour rectangles, slicing crops), on 960x540 pairs in memory, one thread.
Same probabilities as goat-augment's default pipeline, plus the occlusion update for masking.

Written for this project from the published recipes; not their code. Needs numpy, Pillow and
opencv-python-headless.

    goat-synth --out /tmp/frames --count 8 --width 960 --height 540 --max-disparity 160 \
        --layout sceneflow --seed 3
    python3 tools/bench/augment_opencv_baseline.py /tmp/frames
"""
import pathlib
import sys
import time

import cv2
import numpy as np
from PIL import Image, ImageEnhance

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "pyutil"))
from pfm import read_pfm  # noqa: E402

cv2.setNumThreads(1)


def chromatic(img, rng):
    b, c, g = rng.uniform(0.8, 1.2, 3)
    pil = Image.fromarray(img)
    pil = ImageEnhance.Brightness(pil).enhance(b)
    pil = ImageEnhance.Contrast(pil).enhance(c)
    lut = np.clip(255.0 * (np.arange(256) / 255.0) ** g, 0, 255).astype(np.uint8)
    return cv2.LUT(np.asarray(pil), lut)


def augment(left, right, disp, occ, rng):
    if rng.random() < 0.2:
        left, right = chromatic(left, rng), chromatic(right, rng)
    else:
        state = rng.bit_generator.state
        left = chromatic(left, rng)
        rng.bit_generator.state = state
        right = chromatic(right, rng)
    if rng.random() < 0.5:
        dy = rng.uniform(-2, 2)
        m = np.float32([[1, 0, 0], [0, 1, dy]])
        right = cv2.warpAffine(right, m, (right.shape[1], right.shape[0]), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
    if rng.random() < 0.09:
        left, right = np.flipud(left).copy(), np.flipud(right).copy()
        disp, occ = np.flipud(disp).copy(), np.flipud(occ).copy()
    if rng.random() < 0.5:
        h, w = right.shape[:2]
        rw, rh = rng.integers(40, 121), rng.integers(40, 181)
        x0, y0 = rng.integers(0, w - rw + 1), rng.integers(0, h - rh + 1)
        right = right.copy()
        right[y0:y0 + rh, x0:x0 + rw] = right.reshape(-1, 3).mean(axis=0)
        target = np.round(np.arange(w)[None] - disp)
        rows = np.arange(h)[:, None]
        hidden = (target >= x0) & (target < x0 + rw) & (rows >= y0) & (rows < y0 + rh)
        occ = occ | hidden
    h, w = left.shape[:2]
    y0, x0 = rng.integers(0, h - 320 + 1), rng.integers(0, w - 640 + 1)
    crop = lambda a: a[y0:y0 + 320, x0:x0 + 640].copy()
    return crop(left), crop(right), crop(disp), crop(occ)


def main():
    root = pathlib.Path(sys.argv[1])
    samples = []
    for lp in sorted(root.glob("**/disparity/**/left/*.pfm"))[:8]:
        img = lambda side: np.array(Image.open(str(lp).replace("disparity", "frames_cleanpass")
                                               .replace("/left/", f"/{side}/").replace(".pfm", ".png")))
        # read_pfm gives a flipped (strided) view; the chain is timed on a contiguous disparity.
        samples.append((img("left"), img("right"), read_pfm(lp).copy(), np.zeros(read_pfm(lp).shape, bool)))
    rng = np.random.default_rng(0)
    rounds = 25
    t = time.perf_counter()
    for _ in range(rounds):
        for s in samples:
            augment(*s, rng)
    secs = time.perf_counter() - t
    n = rounds * len(samples)
    print(f"python baseline (PIL + OpenCV + numpy), 960x540, 1 thread: {n} pairs, "
          f"{n / secs:.1f} pairs/s ({1000 * secs / n:.2f} ms/pair)")


if __name__ == "__main__":
    main()

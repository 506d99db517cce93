#!/usr/bin/env python3
"""Baseline for `cargo bench --bench occgen`: the per-frame job done the way the field does it
today, in numpy on one thread. A PFM reader of the usual kind (header lines, np.fromfile, flipud),
the STTR/GOAT left-right rule (truncation, |d| > 1, x - d <= 0 / x + d >= W out of view, d <= 0
not occluded) as STTR's `find_occ_mask` computes it (`tools/reference/sttr_rule.py`, the one NumPy
transcription the tests and benchmarks share), and writing each view as .npy (np.save) and a
1-bit PNG (Pillow).

The PFM reader is written for this project; the rule is STTR's. Needs numpy and Pillow.

    goat-synth --out /tmp/frames --count 40 --width 960 --height 540 --max-disparity 160 \
        --layout sceneflow --seed 3
    python3 tools/bench/occgen_numpy_baseline.py /tmp/frames /tmp/baseline-out
"""
import pathlib
import sys
import time

import numpy as np
from PIL import Image

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "reference"))
from sttr_rule import find_occ_mask as occlusion  # noqa: E402


def read_pfm(path):
    with open(path, "rb") as f:
        magic = f.readline().strip()
        channels = 3 if magic == b"PF" else 1
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline().strip())
        data = np.fromfile(f, "<f4" if scale < 0 else ">f4")
    return np.flipud(data.reshape(h, w, channels)[..., 0] if channels == 3 else data.reshape(h, w))


def main():
    root, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    lefts = sorted(root.glob("**/disparity/**/left/*.pfm"))
    repeat = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    t_read = t_mask = t_write = 0.0
    n = 0
    for _ in range(repeat):
        for lp in lefts:
            rp = lp.parent.parent / "right" / lp.name
            t0 = time.perf_counter()
            dl, dr = read_pfm(lp), read_pfm(rp)
            t1 = time.perf_counter()
            ol, orr = occlusion(dl, dr)
            t2 = time.perf_counter()
            for side, m in (("left", ol), ("right", orr)):
                stem = out / f"{n:05d}.{side}"
                stem.parent.mkdir(parents=True, exist_ok=True)
                np.save(f"{stem}.npy", m)
                Image.fromarray(m).save(f"{stem}.png")
            t3 = time.perf_counter()
            t_read += t1 - t0
            t_mask += t2 - t1
            t_write += t3 - t2
            n += 1
    total = t_read + t_mask + t_write
    print(f"numpy baseline: {n} frames, {n / total:.1f} frames/s on one thread; per frame "
          f"read {1000 * t_read / n:.2f} ms, masks {1000 * t_mask / n:.2f} ms, "
          f"write {1000 * t_write / n:.2f} ms")


if __name__ == "__main__":
    main()

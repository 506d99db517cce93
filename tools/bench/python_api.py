"""goat_data from Python against the NumPy/PIL code a PyTorch Dataset uses today, side by side.

1. Per-frame occlusion masks of a 960x540 SceneFlow pair: goat_data.occlusion(..., "sttr")
   against STTR's find_occ_mask in NumPy (utilities/misc.py, np.int as np.int64).
2. A Dataset.__getitem__ that reads the pair (two PNGs, two PFMs) and computes both masks:
   goat_data's readers and occlusion against PIL + STTR's readPFM + find_occ_mask.

Rounds are interleaved (A, B, A, B, ...); medians are reported, with the ratio. goat_data runs on
one thread (RAYON_NUM_THREADS=1, set before import) so the comparison is core for core.

Usage: python3 tools/bench/python_api.py SCENEFLOW_FRAME_DIR [ROUNDS]
(SCENEFLOW_FRAME_DIR holds RGB_cleanpass/{left,right}/NAME.png and disparity/{left,right}/NAME.pfm,
e.g. ../shared/data/sceneflow/A-0032-0006).
"""

import os

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import pathlib  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

import goat_data  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "reference"))
from sttr_rule import find_occ_mask, read_pfm_sttr  # noqa: E402


def timed(f, rounds):
    out = []
    for _ in range(rounds):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return out


def main():
    frame = pathlib.Path(sys.argv[1])
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 15
    name = frame.name
    files = {
        "left": frame / "RGB_cleanpass" / "left" / f"{name}.png",
        "right": frame / "RGB_cleanpass" / "right" / f"{name}.png",
        "dl": frame / "disparity" / "left" / f"{name}.pfm",
        "dr": frame / "disparity" / "right" / f"{name}.pfm",
    }
    dl, _ = read_pfm_sttr(files["dl"])
    dr, _ = read_pfm_sttr(files["dr"])
    dl32, dr32 = np.ascontiguousarray(dl, np.float32), np.ascontiguousarray(dr, np.float32)
    a = goat_data.occlusion(dl32, dr32, "sttr")
    b = find_occ_mask(dl, dr)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]), "masks differ"

    def item_goat():
        left = goat_data.read_image(files["left"])
        right = goat_data.read_image(files["right"])
        d0, _ = goat_data.read_disparity(files["dl"])
        d1, _ = goat_data.read_disparity(files["dr"])
        o0, o1 = goat_data.occlusion(d0, d1, "sttr")
        return left, right, d0, o0, o1

    def item_numpy():
        left = np.array(Image.open(files["left"]).convert("RGB"))
        right = np.array(Image.open(files["right"]).convert("RGB"))
        d0, _ = read_pfm_sttr(files["dl"])
        d1, _ = read_pfm_sttr(files["dr"])
        o0, o1 = find_occ_mask(d0, d1)
        return left, right, d0, o0, o1

    results = {k: [] for k in ["mask_goat", "mask_numpy", "item_goat", "item_numpy"]}
    for _ in range(rounds):
        results["mask_goat"] += timed(lambda: goat_data.occlusion(dl32, dr32, "sttr"), 3)
        results["mask_numpy"] += timed(lambda: find_occ_mask(dl, dr), 3)
        results["item_goat"] += timed(item_goat, 1)
        results["item_numpy"] += timed(item_numpy, 1)
    med = {k: statistics.median(v) for k, v in results.items()}
    print(f"frame {name} {dl.shape[1]}x{dl.shape[0]}, {rounds} interleaved rounds, "
          f"RAYON_NUM_THREADS={os.environ['RAYON_NUM_THREADS']}")
    print(f"occlusion masks (both views): goat_data {1e3 * med['mask_goat']:.2f} ms, "
          f"numpy {1e3 * med['mask_numpy']:.2f} ms: {med['mask_numpy'] / med['mask_goat']:.1f}x")
    print(f"__getitem__ (2 PNG + 2 PFM + masks): goat_data {1e3 * med['item_goat']:.2f} ms, "
          f"numpy/PIL {1e3 * med['item_numpy']:.2f} ms: {med['item_numpy'] / med['item_goat']:.1f}x")


if __name__ == "__main__":
    main()

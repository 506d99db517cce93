"""goat_data.StereoDataset against torchvision's stereo datasets, per sample on one core.

A benchmark, not a test (torch and torchvision are not CI dependencies): run it with an
interpreter that has them and goat_data (a release build), pinned to one core:

    taskset -c 0 python tools/bench/python_dataset.py --goat-synth target/release/goat-synth \
        [--kitti ../shared/data/kitti2015/000046_10] [--rounds 5] [--out results.json]

It writes goat-synth trees at the datasets' sizes (KITTI 2015 1242x375, SceneFlow 960x540,
Sintel 1024x436; 8 distinct frames each) into a temporary directory, arranges them under the
names torchvision's classes expect (symbolic links; KITTI's `disp_occ_1`, which torchvision
reads as the right view's disparity, links to `disp_occ_0`), and times, interleaved round by
round, torchvision's `ds[i]` with `np.asarray` of every element against goat-data's `ds[i]`
(images, disparity, validity, and occlusion masks where torchvision has none, counted against
goat-data: SceneFlow's from the left-right check, Sintel's from its files). Also the stages:
each image decoded, the disparity decoded. Medians per sample over the rounds.

With ``--openstereo DIR`` (a checkout of github.com/XiandaGuo/OpenStereo; its readers need
opencv-python-headless besides Pillow and numpy), OpenStereo's own ``KittiDataset``,
``SceneFlowDataset`` (right disparity on: goat-data's check reads both views) and
``SintelDataset`` readers are timed in the same interleaved rounds, over lists written for the
same trees, imported as tools/parity/openstereo_compare.py does (no transform: the sample as
the reader makes it, sliced to the crop like torchvision's).
"""

import argparse
import json
import os
import pathlib
import random
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def synth(binary, out, layout, w, h, count, seed):
    subprocess.run([binary, "--out", str(out), "--layout", layout, "--count", str(count),
                    "--width", str(w), "--height", str(h), "--max-disparity", "160",
                    "--seed", str(seed), "--quiet"], check=True)


def link(src, dst):
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.symlink_to(src)


def trees(binary, tmp, kitti_real, count):
    t = {}
    synth(binary, tmp / "k", "kitti2015", 1242, 375, count, 1)
    synth(binary, tmp / "s", "sceneflow", 960, 540, count, 2)
    synth(binary, tmp / "i", "sintel", 1024, 436, count, 3)
    k = tmp / "tv-kitti" / "Kitti2015" / "training"
    for d in ("image_2", "image_3", "disp_occ_0"):
        link(tmp / "k" / "kitti_2015" / "training" / d, k / d)
    for f in sorted((tmp / "k" / "kitti_2015" / "training" / "disp_occ_0").iterdir()):
        link(f, k / "disp_occ_1" / f.name)
    t["kitti2015"] = (tmp / "tv-kitti", tmp / "k" / "kitti_2015", "Kitti2015Stereo", {})
    link(tmp / "s" / "sceneflow", tmp / "tv-sf" / "SceneFlow" / "FlyingThings3D")
    t["sceneflow"] = (tmp / "tv-sf", tmp / "s" / "sceneflow", "SceneFlowStereo",
                      {"variant": "FlyingThings3D", "pass_name": "clean"})
    link(tmp / "i" / "sintel", tmp / "tv-sintel" / "Sintel")
    t["sintel"] = (tmp / "tv-sintel", tmp / "i" / "sintel", "SintelStereo", {"pass_name": "clean"})
    if kitti_real:
        # goat-data scans the real frame where it lies (a scan follows no link out of its root).
        r = tmp / "tv-kitti-real" / "Kitti2015" / "training"
        for d in ("image_2", "image_3", "disp_occ_0"):
            for f in sorted((kitti_real / d).iterdir()):
                link(f.resolve(), r / d / f.name)
                if d == "disp_occ_0":
                    link(f.resolve(), r / "disp_occ_1" / f.name)
        t["kitti2015-real"] = (tmp / "tv-kitti-real", kitti_real, "Kitti2015Stereo", {})
    return t


def tv_item(ds, i, crop=None, rng=None):
    """torchvision's sample `i` as arrays; with `crop` (height, width), each array sliced to
    one random window of that size (a view: no copy, counted in torchvision's favour)."""
    out = [np.asarray(x) for x in ds[i] if x is not None]
    if crop is None:
        return out
    h, w = out[0].shape[:2]
    y, x = rng.randint(0, h - crop[0]), rng.randint(0, w - crop[1])
    return [a[..., y:y + crop[0], x:x + crop[1]] if a.ndim == 3 and a.shape[0] == 1
            else a[y:y + crop[0], x:x + crop[1]] for a in out]


def os_lists(fam, root):
    """OpenStereo's list rows (relative to `root`) for the frames of goat-data's tree `root`:
    left, right, disparity in the order its readers unpack them."""
    root = pathlib.Path(root)
    rel = lambda p: str(p.relative_to(root))  # noqa: E731
    if fam.startswith("kitti2015"):
        lefts = sorted(root.glob("**/image_2/*_10.png"))
        return [(rel(p), rel(p.parent.parent / "image_3" / p.name),
                 rel(p.parent.parent / "disp_occ_0" / p.name)) for p in lefts]
    if fam == "sceneflow":
        lefts = sorted(root.glob("frames_cleanpass/**/left/*.png"))
        return [(rel(p), rel(p.parent.parent / "right" / p.name),
                 rel(root / "disparity" / p.relative_to(root / "frames_cleanpass").with_suffix(".pfm")))
                for p in lefts]
    if fam == "sintel":
        lefts = sorted(root.glob("training/clean_left/*/*.png"))
        return [(rel(p), rel(root / "training" / "clean_right" / p.parent.name / p.name),
                 rel(root / "training" / "disparities" / p.parent.name / p.name)) for p in lefts]
    return []


OS_CLASSES = {"kitti2015": ("kitti_dataset", "KittiDataset", {"RETURN_RIGHT_DISP": False}),
              "kitti2015-real": ("kitti_dataset", "KittiDataset", {"RETURN_RIGHT_DISP": False}),
              "sceneflow": ("sceneflow_dataset", "SceneFlowDataset", {"RETURN_RIGHT_DISP": True}),
              "sintel": ("sintel_dataset", "SintelDataset", {"RETURN_RIGHT_DISP": False})}


def os_item(ds, i, crop=None, rng=None):
    """OpenStereo's sample `i`: its arrays, sliced to one random `crop` window (views)."""
    out = [np.asarray(v) for v in ds[i].values() if isinstance(v, np.ndarray)]
    if crop is None:
        return out
    h, w = out[0].shape[:2]
    y, x = rng.randint(0, h - crop[0]), rng.randint(0, w - crop[1])
    return [a[y:y + crop[0], x:x + crop[1]] for a in out]


def timed(f, n):
    """Per-call times of f(i) for i in 0..n, in ms."""
    ts = []
    for i in range(n):
        t0 = time.perf_counter()
        f(i)
        ts.append((time.perf_counter() - t0) * 1e3)
    return ts


def tv_collate(batch):
    return [np.stack([np.asarray(s[k]) for s in batch]) for k in range(len(batch[0]))
            if batch[0][k] is not None]


def loader_rate(ds, collate, workers, epochs, batch_size=4):
    """Samples per second through a DataLoader with `workers` workers (fork), after one
    warm-up epoch (the workers' start)."""
    import torch

    dl = torch.utils.data.DataLoader(ds, batch_size=batch_size, num_workers=workers,
                                     collate_fn=collate, persistent_workers=workers > 0,
                                     multiprocessing_context="fork" if workers else None)
    for _ in dl:
        pass
    t0, n = time.perf_counter(), 0
    for _ in range(epochs):
        for b in dl:
            n += len(b["meta"]) if isinstance(b, dict) else len(b[0])
    return n / (time.perf_counter() - t0)


def rss_mb():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--goat-synth", required=True)
    p.add_argument("--kitti", type=pathlib.Path, default=None)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--count", type=int, default=8)
    p.add_argument("--out", type=pathlib.Path, default=None)
    p.add_argument("--loader-workers", type=int, default=2,
                   help="also the DataLoader rate with this many workers (0: skip)")
    p.add_argument("--crop", type=int, nargs=2, metavar=("H", "W"), default=None,
                   help="both sides take a random HxW window of each sample (GOAT trains on "
                        "320 640); goat_data crops in Rust, torchvision's arrays are sliced")
    p.add_argument("--memory-samples", type=int, default=10000,
                   help="also the RSS growth over this many reads (0: skip)")
    p.add_argument("--openstereo", type=pathlib.Path, default=None,
                   help="an OpenStereo checkout: also time its readers of the same trees")
    a = p.parse_args()
    osd = None
    if a.openstereo:
        sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "parity"))
        import openstereo_compare as osd

        osd.load_openstereo(str(a.openstereo))
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    import torch
    import torchvision
    from PIL import Image

    import goat_data

    crop_rng = random.Random(0)

    torch.set_num_threads(1)
    results = {"torch": torch.__version__, "torchvision": torchvision.__version__,
               "cpu_affinity": sorted(os.sched_getaffinity(0)), "families": {}}
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        for fam, (tv_root, our_root, cls, kw) in trees(a.goat_synth, tmp, a.kitti, a.count).items():
            tv = getattr(torchvision.datasets, cls)(str(tv_root), **kw)
            ours = goat_data.StereoDataset(our_root, crop=a.crop)
            n = min(len(tv), len(ours))
            assert n > 0, fam
            other = None
            if osd and fam in OS_CLASSES and os_lists(fam, our_root):
                rows = os_lists(fam, our_root)
                lst = tmp / f"openstereo-{fam}.txt"
                osd.write_list(lst, rows)
                module, cls_name, extra = OS_CLASSES[fam]
                other = osd.os_dataset(module, cls_name, str(our_root), str(lst), extra)
                n = min(n, len(other))
            # Warm the page cache and the code paths once.
            timed(lambda i: tv_item(tv, i, a.crop, crop_rng), n)
            timed(lambda i: ours[i], n)
            runs = {"torchvision": [], "goat_data": []}
            if other is not None:
                timed(lambda i: os_item(other, i, a.crop, crop_rng), n)
                runs["openstereo"] = []
            for _ in range(a.rounds):
                runs["torchvision"] += timed(lambda i: tv_item(tv, i, a.crop, crop_rng), n)
                runs["goat_data"] += timed(lambda i: ours[i], n)
                if other is not None:
                    runs["openstereo"] += timed(lambda i: os_item(other, i, a.crop, crop_rng), n)
            rec = ours.record(0)
            left = pathlib.Path(rec["root"]) / rec["left"]
            disp = pathlib.Path(rec["root"]) / rec["disp_left"]
            stages = {
                "goat_data image": timed(lambda i: goat_data.read_image(left), 10),
                "PIL image": timed(lambda i: np.asarray(Image.open(left).convert("RGB")), 10),
                "goat_data disparity": timed(
                    lambda i: goat_data.read_disparity(disp, family=rec["dataset"]), 10),
            }
            med = {k: statistics.median(v) for k, v in runs.items()}
            s = ours[0]
            results["families"][fam] = {
                "samples": n,
                "size": list(s["img_left"].shape[:2]),
                "goat_data_occlusion": s["meta"]["occlusion"],
                "median_ms": med,
                "ratio": med["torchvision"] / med["goat_data"],
                "ratio_openstereo": (med["openstereo"] / med["goat_data"]
                                     if "openstereo" in med else None),
                "stages_median_ms": {k: statistics.median(v) for k, v in stages.items()},
            }
            print(f"{fam:16} {n} samples {s['img_left'].shape[1]}x{s['img_left'].shape[0]}: "
                  f"torchvision {med['torchvision']:.1f} ms, goat_data {med['goat_data']:.1f} ms "
                  f"({s['meta']['occlusion']}), {med['torchvision'] / med['goat_data']:.2f}x; "
                  + ", ".join(f"{k} {statistics.median(v):.1f}" for k, v in stages.items())
                  + (f"; OpenStereo {med['openstereo']:.1f} ms, "
                     f"{med['openstereo'] / med['goat_data']:.2f}x" if "openstereo" in med else ""),
                  flush=True)
            if a.loader_workers and fam == "kitti2015":
                rates = {}
                for _ in range(2):  # interleaved
                    rates.setdefault("torchvision", []).append(
                        loader_rate(tv, tv_collate, a.loader_workers, 4))
                    rates.setdefault("goat_data", []).append(
                        loader_rate(ours, goat_data.collate, a.loader_workers, 4))
                best = {k: max(v) for k, v in rates.items()}
                results["loader"] = {"family": fam, "workers": a.loader_workers,
                                     "samples_per_s": best,
                                     "ratio": best["goat_data"] / best["torchvision"]}
                print(f"DataLoader, {a.loader_workers} workers, {fam}: torchvision "
                      f"{best['torchvision']:.0f}/s, goat_data {best['goat_data']:.0f}/s, "
                      f"{best['goat_data'] / best['torchvision']:.2f}x", flush=True)
            if a.memory_samples and fam == "kitti2015":
                for i in range(n):
                    ours[i]
                before = rss_mb()
                for k in range(a.memory_samples):
                    ours[(k // n, k % n)]
                after = rss_mb()
                results["memory"] = {"family": fam, "samples": a.memory_samples,
                                     "rss_before_mb": before, "rss_after_mb": after}
                print(f"RSS over {a.memory_samples} {fam} samples: {before:.1f} -> {after:.1f} MB",
                      flush=True)
    if a.out:
        a.out.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main())

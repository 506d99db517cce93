#!/usr/bin/env python3
"""Dump what torchvision's stereo datasets return, for parity checks against goat-data.

A developer tool, not part of the goat-data package, its tests or CI: it needs torch and
torchvision, which goat-data does not depend on. Run it with an interpreter that has them:

    taskset -c 0 /work/venv-torch/bin/python tools/parity/torchvision_dump.py \
        --trees /work/parity/trees --out /work/parity/dump [--timing /work/parity/timing.json]

--trees holds one folder per tree (`carla`, `kitti2015`, `real-kitti2015`, ...), each a root
that the torchvision class is constructed with (see CONFIGS). For every config it writes
OUT/<id>/<index>.npz, where <id> is the class name for the synthetic tree and
<Class>-<suffix> for the others, holding:

    left, right            uint8 (H, W, 3): np.asarray of the PIL images torchvision returns
    disparity              float32 (H, W): the returned (1, H, W) array squeezed (absent if None)
    valid                  bool (H, W): the returned valid mask (absent if torchvision gives none)
    left_path, right_path  str: the image paths torchvision used (dataset._images[index])
    disparity_path, disparity_right_path  str: dataset._disparities[index] ('' for None)
    tuple_len              int: 3 or 4, the length of the tuple ds[index] returned
    disparity_dtype        str: the dtype torchvision returned before the float32 cast

and OUT/index.json with, per config: class, kwargs, root, sample count and, per sample,
the paths (as used and resolved), shapes, dtypes and a few statistics. The dump is
deterministic: same trees and environment give byte-identical files (npz members carry a
fixed timestamp). Timings (--timing) are kept in their own file since they are not.
"""
from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import sys
import time
import warnings
import zipfile

import numpy as np

# (id, torchvision class, constructor kwargs, tree folder under --trees)
CONFIGS: list[tuple[str, str, dict, str]] = [
    # synthetic trees (goat-synth)
    ("CarlaStereo", "CarlaStereo", {}, "carla"),
    ("Kitti2012Stereo", "Kitti2012Stereo", {"split": "train"}, "kitti2012"),
    ("Kitti2015Stereo", "Kitti2015Stereo", {"split": "train"}, "kitti2015"),
    ("Middlebury2014Stereo", "Middlebury2014Stereo",
     {"split": "train", "calibration": "perfect", "use_ambient_views": False}, "middlebury2014"),
    ("CREStereo", "CREStereo", {}, "crestereo"),
    ("FallingThingsStereo", "FallingThingsStereo", {"variant": "both"}, "fallingthings"),
    ("SceneFlowStereo", "SceneFlowStereo", {"variant": "FlyingThings3D", "pass_name": "clean"}, "sceneflow"),
    ("SceneFlowStereo-Monkaa", "SceneFlowStereo", {"variant": "Monkaa", "pass_name": "clean"}, "sceneflow"),
    ("SceneFlowStereo-Driving", "SceneFlowStereo", {"variant": "Driving", "pass_name": "clean"}, "sceneflow"),
    ("SintelStereo", "SintelStereo", {"pass_name": "both"}, "sintel"),
    ("InStereo2k", "InStereo2k", {"split": "train"}, "instereo2k"),
    ("ETH3DStereo", "ETH3DStereo", {"split": "train"}, "eth3d"),
    # real samples (symlinks into shared/data)
    ("CarlaStereo-real-carla", "CarlaStereo", {}, "real-carla"),
    ("Kitti2015Stereo-real-kitti2015", "Kitti2015Stereo", {"split": "train"}, "real-kitti2015"),
    ("Middlebury2014Stereo-real-middlebury2014", "Middlebury2014Stereo",
     {"split": "train", "calibration": "perfect", "use_ambient_views": False}, "real-middlebury2014"),
    ("Middlebury2014Stereo-real-middeval3q", "Middlebury2014Stereo",
     {"split": "train", "calibration": "perfect", "use_ambient_views": False}, "real-middeval3q"),
    ("ETH3DStereo-real-eth3d", "ETH3DStereo", {"split": "train"}, "real-eth3d"),
    ("SceneFlowStereo-real-sceneflow", "SceneFlowStereo",
     {"variant": "FlyingThings3D", "pass_name": "clean"}, "real-sceneflow"),
]


def save_npz(path: str, arrays: dict) -> None:
    """np.savez_compressed, but with a fixed member timestamp so reruns are byte-identical."""
    tmp = path + ".tmp"
    with zipfile.ZipFile(tmp, "w") as zf:
        for key in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[key]), allow_pickle=False)
            info = zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue())
    os.replace(tmp, path)


def _f(x) -> float | None:
    return None if x is None else float(x)


def disparity_stats(d: np.ndarray) -> dict:
    finite = np.isfinite(d)
    fin = d[finite]
    return {
        "finite": int(finite.sum()),
        "posinf": int(np.isposinf(d).sum()),
        "neginf": int(np.isneginf(d).sum()),
        "nan": int(np.isnan(d).sum()),
        "zero": int((d == 0).sum()),
        "min_finite": _f(fin.min()) if fin.size else None,
        "max_finite": _f(fin.max()) if fin.size else None,
        "sum_finite": _f(fin.astype(np.float64).sum()) if fin.size else None,
    }


def build(tv_datasets, cls_name: str, kwargs: dict, root: str):
    return getattr(tv_datasets, cls_name)(root, **kwargs)


def dump_config(ds, out_dir: str) -> list[dict]:
    os.makedirs(out_dir)
    samples = []
    for i in range(len(ds)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sample = ds[i]
        left, right, disp = sample[0], sample[1], sample[2]
        valid = sample[3] if len(sample) == 4 else None
        arrays: dict = {"left": np.asarray(left), "right": np.asarray(right)}
        for k in ("left", "right"):
            a = arrays[k]
            if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
                raise ValueError(f"sample {i}: {k} is {a.dtype} {a.shape}, expected uint8 HxWx3")
        img_l, img_r = ds._images[i]
        disp_l, disp_r = ds._disparities[i]
        arrays["left_path"] = np.array(str(img_l))
        arrays["right_path"] = np.array(str(img_r))
        arrays["disparity_path"] = np.array("" if disp_l is None else str(disp_l))
        arrays["disparity_right_path"] = np.array("" if disp_r is None else str(disp_r))
        arrays["tuple_len"] = np.array(len(sample), dtype=np.int64)
        rec: dict = {
            "index": i,
            "file": f"{i}.npz",
            "tuple_len": len(sample),
            "images": [str(img_l), str(img_r)],
            "images_resolved": [os.path.realpath(img_l), os.path.realpath(img_r)],
            "disparities": [None if p is None else str(p) for p in (disp_l, disp_r)],
            "disparities_resolved": [None if p is None else os.path.realpath(p) for p in (disp_l, disp_r)],
            "left_shape": list(arrays["left"].shape),
            "right_shape": list(arrays["right"].shape),
            "left_mode": getattr(left, "mode", None),
            "warnings": sorted({f"{w.category.__name__}: {w.message}" for w in caught}),
        }
        d = returned(rec, "disparity", disp)
        if d is not None:
            if d.ndim == 3 and d.shape[0] == 1:
                d = d[0]
            d32 = d.astype(np.float32)
            with np.errstate(invalid="ignore"):
                same = np.array_equal(d32.astype(d.dtype), d, equal_nan=True)
            rec["disparity_float32_cast_exact"] = bool(same)
            arrays["disparity"] = d32
            arrays["disparity_dtype"] = np.array(str(d.dtype))
            rec["disparity"] = disparity_stats(d32)
        v = returned(rec, "valid", valid)
        if v is not None:
            v = v.astype(bool)
            arrays["valid"] = v
            rec["valid"] = {"true": int(v.sum()), "total": int(v.size)}
        save_npz(os.path.join(out_dir, f"{i}.npz"), arrays)
        samples.append(rec)
    return samples


def returned(rec: dict, name: str, x):
    """`x` as an array, its shape and dtype as torchvision returned them recorded in `rec` as
    `{name}_returned_shape` and `{name}_returned_dtype`; `None` (recorded as `rec[name] = None`)
    when torchvision returned none."""
    if x is None:
        rec[name] = None
        return None
    a = np.asarray(x)
    rec[f"{name}_returned_shape"] = list(a.shape)
    rec[f"{name}_returned_dtype"] = str(a.dtype)
    return a


def _consume(sample) -> None:
    np.asarray(sample[0])
    np.asarray(sample[1])
    if sample[2] is not None:
        np.asarray(sample[2])
    if len(sample) == 4 and sample[3] is not None:
        np.asarray(sample[3])


def time_config(ds, passes: int) -> dict:
    n = len(ds)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(n):  # warm-up: page cache, lazy imports
            _consume(ds[i])
        per_pass = []
        for _ in range(passes):
            t0 = time.perf_counter_ns()
            for i in range(n):
                _consume(ds[i])
            per_pass.append((time.perf_counter_ns() - t0) / n / 1e6)
    return {
        "samples": n,
        "passes": passes,
        "mean_ms_per_sample": float(np.mean(per_pass)),
        "median_ms_per_sample": float(np.median(per_pass)),
        "min_ms_per_sample": float(np.min(per_pass)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trees", required=True, help="folder holding one root per tree")
    ap.add_argument("--out", required=True, help="dump folder (its config folders are rewritten)")
    ap.add_argument("--only", nargs="*", default=None, help="config ids to run (default: all)")
    ap.add_argument("--timing", default=None, help="also time ds[i] + np.asarray; write JSON here")
    ap.add_argument("--time-passes", type=int, default=5, help="timed passes over each config")
    args = ap.parse_args(argv)

    import PIL
    import torch
    import torchvision
    from torchvision import datasets as tv_datasets

    torch.set_num_threads(1)
    trees = os.path.abspath(args.trees)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    configs = [c for c in CONFIGS if args.only is None or c[0] in args.only]
    if args.only:
        unknown = set(args.only) - {c[0] for c in CONFIGS}
        if unknown:
            ap.error(f"unknown config ids: {sorted(unknown)}")

    index = {
        "tool": "tools/parity/torchvision_dump.py",
        "versions": {
            "torch": torch.__version__,
            "torchvision": torchvision.__version__,
            "numpy": np.__version__,
            "pillow": PIL.__version__,
        },
        "trees": trees,
        "configs": [],
    }
    timing: dict = {"torch_threads": torch.get_num_threads(),
                    "cpu_affinity": sorted(os.sched_getaffinity(0)), "configs": {}}
    ok = True
    for cid, cls_name, kwargs, tree in configs:
        root = os.path.join(trees, tree)
        entry: dict = {"id": cid, "class": cls_name, "kwargs": kwargs, "tree": tree, "root": root}
        cdir = os.path.join(out, cid)
        if os.path.isdir(cdir):
            shutil.rmtree(cdir)
        try:
            ds = build(tv_datasets, cls_name, kwargs, root)
            entry["count"] = len(ds)
            entry["samples"] = dump_config(ds, cdir)
            if args.timing:
                timing["configs"][cid] = time_config(ds, args.time_passes)
        except Exception as e:  # noqa: BLE001 - reported in the index, exit code 1
            entry["error"] = f"{type(e).__name__}: {e}"
            entry.setdefault("count", 0)
        if entry["count"] < 1 or "error" in entry:
            ok = False
        index["configs"].append(entry)
        t = timing["configs"].get(cid)
        msg = entry.get("error") or f"{entry['count']} samples"
        if t:
            msg += f", {t['mean_ms_per_sample']:.2f} ms/sample"
        print(f"{cid:45s} {msg}", flush=True)

    with open(os.path.join(out, "index.json"), "w") as f:
        json.dump(index, f, indent=1, sort_keys=True)
        f.write("\n")
    if args.timing:
        with open(args.timing, "w") as f:
            json.dump(timing, f, indent=1, sort_keys=True)
            f.write("\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

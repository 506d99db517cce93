#!/usr/bin/env python3
"""StereoCarla depth PNGs read by OpenStereo's own StereoCarla reader (the dataset's authors')
against goat-data, on a goat-synth `stereocarla` tree (docs/parity.md). Runs in the parity
environment (it needs OpenCV and Pillow), never in CI; OpenStereo is fetched for the run, never
committed:

    mkdir -p /tmp/osc/stereo/datasets
    git --git-dir=<mirror of XiandaGuo/OpenStereo> show HEAD:stereo/datasets/carla_dataset.py \
        > /tmp/osc/stereo/datasets/carla_dataset.py
    goat-synth --out /tmp/par/T --layout stereocarla --count 3 --quiet
    PYTHONPATH=<goat_data> /work/venv-torch/bin/python tools/parity/stereocarla_compare.py /tmp/osc /tmp/par/T

Their reader: `CarlaDataset.__getitem__(idx)` (stereo/datasets/carla_dataset.py) on the triple
(left rgb, right rgb, left depth) relative to the root: baseline in cm from the right path's
`baseline_BBB` folder, f_pix 1385.64, `depth = np.array(Image.open(depth_png), float32)` (cm),
`disp = baseline * f_pix / (depth + 1e-6)`, `valid = disp < 512`. Only its module is loaded:
`stereo.datasets.dataset_template.DatasetTemplate` is a stub giving `data_list`, `root`,
`data_info` and an identity `transform`, so their own `__getitem__` runs unchanged. Prints, per
file, the largest difference against `goat_data.StereoDataset`'s `gt_disp` and the pixels whose
validity differs (theirs: `disp < 512`; ours: finite and `valid`), and exits 1 when a difference
exceeds what their +1e-6 explains (d * 1e-6 / depth, plus float32 rounding) or validity differs.
"""

import importlib.util
import pathlib
import sys
import types

import numpy as np
from PIL import Image

import goat_data


class DatasetTemplate:
    """Stand-in for stereo/datasets/dataset_template.py: only what __getitem__ uses."""

    def __init__(self, data_info, data_cfg, mode):
        self.data_info = data_info
        self.root = data_cfg["root"]
        self.data_list = data_cfg["data_list"]
        self.transform = lambda sample: sample
        self.mode = mode


def their_dataset(osc, root, data_list):
    for name in ("stereo", "stereo.datasets"):
        pkg = types.ModuleType(name)
        pkg.__path__ = [str(pathlib.Path(osc, *name.split(".")))]
        sys.modules[name] = pkg
    stub = types.ModuleType("stereo.datasets.dataset_template")
    stub.DatasetTemplate = DatasetTemplate
    sys.modules["stereo.datasets.dataset_template"] = stub
    spec = importlib.util.spec_from_file_location(
        "stereo.datasets.carla_dataset",
        pathlib.Path(osc) / "stereo" / "datasets" / "carla_dataset.py",
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.CarlaDataset(types.SimpleNamespace(), {"root": str(root), "data_list": data_list},
                            "train")


def main(osc, tree):
    ds = goat_data.StereoDataset(tree, occlusion=None, invalid="nan")
    ours_by_triple = {}
    for i in range(len(ds)):
        s = ds[i]
        if s["meta"]["dataset"].split("/")[-1] != "stereocarla":
            continue
        f = s["meta"]["files"]
        ours_by_triple[tuple(str(f[k]) for k in ("left", "right", "disp_left"))] = s
    root = pathlib.Path(tree)
    data_list = [[str(pathlib.Path(p).relative_to(root)) for p in t] for t in ours_by_triple]
    theirs_ds = their_dataset(osc, root, data_list)
    files, pixels, worst, worst_px, mismatched = 0, 0, 0.0, 0.0, 0
    for idx, (triple, s) in enumerate(ours_by_triple.items()):
        t = theirs_ds[idx]
        theirs = t["disp"].astype(np.float64)
        ours = s["gt_disp"].astype(np.float64)
        our_valid = np.isfinite(ours) & s["valid"]
        their_valid = t["valid"]
        both = our_valid & their_valid
        # Their +1e-6 cm on the depth moves d by d * 1e-6 / depth; float32 rounding of either
        # result adds 2^-23 relative each.
        depth = np.asarray(Image.open(triple[2]), dtype=np.float64)
        with np.errstate(divide="ignore"):
            allowed = (ours * 1e-6 / depth + 2 * np.abs(ours) * 2.0 ** -23 + 1e-9)[both]
        excess = np.abs(ours[both] - theirs[both]) / allowed
        diff = float(np.abs(ours[both] - theirs[both]).max()) if both.any() else 0.0
        ratio = float(excess.max()) if both.any() else 0.0
        disagree = int((our_valid != their_valid).sum())
        print(f"{triple[2]} (right {pathlib.Path(triple[1]).parent.parent.name}): "
              f"{int(both.sum())} pixels valid in both, max |goat-data - OpenStereo| {diff:.3g} px "
              f"({ratio:.3g} of allowed); validity disagrees on {disagree}")
        files += 1
        pixels += int(both.sum())
        worst = max(worst, ratio)
        worst_px = max(worst_px, diff)
        mismatched += disagree
    print(f"{files} files, {pixels} pixels compared, max {worst_px:.3g} px ({worst:.3g} of allowed), "
          f"{mismatched} validity pixels differ")
    return 0 if files and worst <= 1.0 and not mismatched else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))

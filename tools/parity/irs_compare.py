#!/usr/bin/env python3
"""IRS disparity EXRs read by IRS's own loader against goat-data, on a goat-synth `irs` tree
(docs/parity.md). Runs in the parity environment (it needs the `OpenEXR` and `Imath` modules:
`pip install OpenEXR`, a version that still has `OpenEXR.InputFile`, e.g. 3.5.5, and imageio,
which the loader imports), never in CI; the IRS repository is fetched for the run, never
committed:

    mkdir -p /tmp/irs/dataloader
    git --git-dir=<mirror of HKBU-HPML/IRS> show HEAD:dataloader/EXRloader.py > /tmp/irs/dataloader/EXRloader.py
    goat-synth --out /tmp/par/T --layout irs --count 3 --quiet
    PYTHONPATH=<goat_data> /work/venv-torch/bin/python tools/parity/irs_compare.py /tmp/irs /tmp/par/T

Their reader: `load_exr(filename)` (dataloader/EXRloader.py, used by IRSLoader.py for `.exr`
disparity, no scale, no flip) = `exr2hdr`: the channel `G` of a one-channel file (R, G, B
otherwise) read as FLOAT with `numpy.fromstring`, squeezed to H x W. NumPy >= 2.3 removed the
binary mode of `fromstring`; when the installed NumPy raises there, the script gives their
module `numpy.frombuffer(...).copy()` in its place (the equivalent that NumPy's deprecation
names), and says so. Prints, per file, the largest difference against
`goat_data.StereoDataset`'s `gt_disp` (left view only: IRS ships no right disparity) and exits 1
unless every file is equal bit for bit (both are float32 read as stored) with the same
non-finite pixels.
"""

import importlib.util
import pathlib
import sys
import types

import numpy as np

import goat_data


def their_loader(irs):
    spec = importlib.util.spec_from_file_location(
        "EXRloader", pathlib.Path(irs) / "dataloader" / "EXRloader.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    try:
        np.fromstring(b"\0\0\0\0", dtype=np.float32)
    except (ValueError, DeprecationWarning):
        shim = types.ModuleType("numpy_with_fromstring")
        shim.__dict__.update(np.__dict__)
        shim.fromstring = lambda s, dtype=float: np.frombuffer(s, dtype=dtype).copy()
        mod.numpy = shim
        print(f"numpy {np.__version__} has no binary fromstring: their module gets "
              "frombuffer(...).copy() in its place")
    return mod.load_exr


def main(irs, tree):
    load_exr = their_loader(irs)
    ds = goat_data.StereoDataset(tree, occlusion=None, invalid="nan")
    files, bad, pixels = 0, 0, 0
    for i in range(len(ds)):
        s = ds[i]
        if s["meta"]["dataset"].split("/")[-1] != "irs":
            continue
        path = s["meta"]["files"]["disp_left"]
        theirs = load_exr(str(path))
        ours = s["gt_disp"]
        same_shape = theirs.shape == ours.shape
        fin = np.isfinite(ours) & np.isfinite(theirs) if same_shape else None
        equal = (same_shape and theirs.dtype == np.float32
                 and np.array_equal(np.isfinite(ours), np.isfinite(theirs))
                 and np.array_equal(ours[fin].view(np.uint32), theirs[fin].view(np.uint32)))
        diff = (float(np.abs(ours[fin].astype(np.float64) - theirs[fin]).max())
                if same_shape and fin.any() else float("nan"))
        print(f"{path}: {theirs.dtype} {theirs.shape} vs {ours.dtype} {ours.shape}, "
              f"{int(fin.sum()) if same_shape else 0} finite pixels, "
              f"max |goat-data - IRS load_exr| {diff:.3g} px, "
              f"{'bit-identical' if equal else 'DIFFERENT'}")
        files += 1
        pixels += int(fin.sum()) if same_shape else 0
        bad += not equal
    print(f"{files} files, {pixels} pixels compared, {bad} different")
    return 0 if files and not bad else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))

#!/usr/bin/env python3
"""ApolloScape stereo disparity PNGs read by the ApolloScape devkit's own evaluation code against
goat-data, on a goat-synth `apolloscape` tree (docs/parity.md). Runs in the parity environment
(it needs OpenCV), never in CI; the devkit is fetched for the run, never committed:

    mkdir -p /tmp/apo/stereo /tmp/apo/utils
    G=<mirror of ApolloScapeAuto/dataset-api>
    git --git-dir=$G show HEAD:stereo/eval_stereo.py > /tmp/apo/stereo/eval_stereo.py
    git --git-dir=$G show HEAD:utils/utils.py > /tmp/apo/utils/utils.py
    goat-synth --out /tmp/par/T --layout apolloscape --count 3 --quiet
    PYTHONPATH=<goat_data> /work/venv-torch/bin/python tools/parity/apolloscape_compare.py /tmp/apo /tmp/par/T

Their reader: `StereoEval.load_disparity(file)` = `np.float32(cv2.imread(file,
IMREAD_UNCHANGED))`, no scale (stereo/eval_stereo.py; the devkit scores in the stored units, the
dataset page gives the x200 factor), and the validity its `update` scores, `fg_mask + bg_mask >
0` of `load_mask` on the files of the same name under `fg_mask/` and `bg_mask/` (uint8
arithmetic, as theirs). Only those methods run: `StereoEval` is built with a stand-in `args`
naming the tree's folders. Prints, per file, the largest relative difference between their
value / 200 and `goat_data.StereoDataset`'s `gt_disp`, and how many pixels the two validities
disagree on; exits 1 when a difference exceeds 1e-6 relative (float32 rounding of v / 200) or a
validity pixel differs.
"""

import importlib.util
import pathlib
import sys
import types

import numpy as np

import goat_data
from tally import Tally


def their_eval(apo, gt_dir):
    # eval_stereo.py imports `utils.utils as uts` (only for its __main__ argument parsing).
    pkg = types.ModuleType("utils")
    pkg.__path__ = [str(pathlib.Path(apo) / "utils")]
    sys.modules["utils"] = pkg
    spec = importlib.util.spec_from_file_location(
        "eval_stereo", pathlib.Path(apo) / "stereo" / "eval_stereo.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    args = types.SimpleNamespace(gt_dir=str(gt_dir), test_dir=str(gt_dir), res_file=None)
    return mod.StereoEval(args)


def main(apo, tree):
    ds = goat_data.StereoDataset(tree, occlusion=None, invalid="nan")
    tally = Tally("devkit/200", 1e-6)
    for i in range(len(ds)):
        s = ds[i]
        if s["meta"]["dataset"].split("/")[-1] != "apolloscape":
            continue
        path = pathlib.Path(s["meta"]["files"]["disp_left"])
        ev = their_eval(apo, path.parent.parent)  # <split>/disparity/<name>.png
        raw = ev.load_disparity(str(path))
        fg = ev.load_mask(f"{ev.fg_mask_path}/{path.stem}.png")
        bg = ev.load_mask(f"{ev.bg_mask_path}/{path.stem}.png")
        their_valid = fg + bg > 0  # eval_stereo.py update(), uint8 + uint8 as there
        theirs = raw.astype(np.float64) / 200.0
        ours = s["gt_disp"].astype(np.float64)
        our_valid = np.isfinite(ours) & s["valid"]
        both = our_valid & their_valid
        disagree = int((our_valid != their_valid).sum())
        tally.file(path, ours, theirs, both, disagree,
                   f"validity disagrees on {disagree} (ours only "
                   f"{int((our_valid & ~their_valid).sum())}, devkit only "
                   f"{int((their_valid & ~our_valid).sum())}); raw {raw.min():.0f}..{raw.max():.0f}, "
                   f"fg {np.unique(fg)}, bg {np.unique(bg)}")
    return tally.verdict()


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))

#!/usr/bin/env python3
"""SYNTHIA-SF depth PNGs decoded with a THIRD-PARTY formula against goat-data, on a goat-synth
`synthiasf` tree (docs/parity.md). Runs in the parity environment (it needs Pillow), never in CI:

    goat-synth --out /tmp/par/T --layout synthiasf --count 3 --quiet
    PYTHONPATH=<goat_data> /work/venv-torch/bin/python tools/parity/synthiasf_compare.py /tmp/par/T

SYNTHIA-SF has no official reader (docs/dataset-families.md, "SYNTHIA-SF"). The formula here is
the one a third-party reader documents in its `_load_depth`, written out independently (no code
of that reader is fetched or copied; nothing here confirms the dataset's own encoding):

    img   = PIL.Image.open(depth_png) as an array, R G B uint8
    depth = (R + G * 256 + B * 65536) / (256**3 - 1) * 1000          # metres
    disp  = 0.6 * 847.630211643 / depth                              # baseline 0.6 m, fx px

computed in float64. Both views: `gt_disp` against `DepthLeft/` (files `disp_left`) and
`disp_right` against `DepthRight/` (files `disp_right`). Depth 0 has no disparity in goat-data;
that reader replaces it by 0.1 m first, so those pixels are counted, not compared. Prints, per
file, the largest relative difference and exits 1 when one exceeds 1e-6 (goat-data returns
float32: 2^-24 relative rounding) or a pixel with non-zero depth has no disparity in goat-data.
"""

import pathlib
import sys

import numpy as np
from PIL import Image

import goat_data
from tally import Tally

FX, BASELINE = 847.630211643, 0.6  # third-party values ("coming from the corresponding paper")


def third_party_disp(path):
    img = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    depth = (img[:, :, 0] + img[:, :, 1] * 256 + img[:, :, 2] * 65536) / (256 ** 3 - 1) * 1000
    with np.errstate(divide="ignore"):
        return np.where(depth > 0, BASELINE * FX / depth, np.nan), depth


def main(tree):
    ds = goat_data.StereoDataset(tree, occlusion=None, invalid="nan")
    tally = Tally("third-party", 1e-6)
    for i in range(len(ds)):
        s = ds[i]
        if s["meta"]["dataset"].split("/")[-1] not in ("synthia-sf", "synthiasf"):
            continue
        for key, valid_key, field in (("gt_disp", "valid", "disp_left"),
                                      ("disp_right", "valid_right", "disp_right")):
            path = pathlib.Path(s["meta"]["files"][field])
            theirs, depth = third_party_disp(path)
            ours = s[key].astype(np.float64)
            our_valid = np.isfinite(ours) & s[valid_key]
            both = our_valid & np.isfinite(theirs)
            lost = int((np.isfinite(theirs) & ~our_valid).sum())
            extra = int((our_valid & ~np.isfinite(theirs)).sum())
            px = float(np.abs(ours[both] - theirs[both]).max()) if both.any() else 0.0
            tally.file(path, ours, theirs, both, lost + extra,
                       f"abs {px:.3g} px; depth 0: {int((depth == 0).sum())}; valid in third-party "
                       f"only {lost}, goat-data only {extra}")
    return tally.verdict()


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

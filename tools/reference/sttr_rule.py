"""STTR's PFM reader and occlusion rule, transcribed in NumPy: the baseline and the reference
that goat_data's tests and benchmark compare with (mli0603/stereo-transformer@44703b0,
utilities/python_pfm.py readPFM and utilities/misc.py find_occ_mask, with np.int as np.int64,
which NumPy >= 1.24 removed; docs/goat.md, The STTR rule)."""

import re

import numpy as np


def read_pfm_sttr(path):
    """STTR's readPFM (utilities/python_pfm.py), as a Dataset uses it."""
    with open(path, "rb") as file:
        header = file.readline().rstrip()
        color = header == b"PF"
        dim = re.match(rb"^(\d+)\s(\d+)\s$", file.readline())
        width, height = map(int, dim.groups())
        scale = float(file.readline().rstrip())
        endian = "<" if scale < 0 else ">"
        data = np.fromfile(file, endian + "f")
    shape = (height, width, 3) if color else (height, width)
    return np.flipud(np.reshape(data, shape)), abs(scale)


def find_occ_mask(disp_left, disp_right):
    w = disp_left.shape[-1]
    coord = np.linspace(0, w - 1, w)[None,]
    # STTR writes the left and the right half out in full; they are the same steps with the views
    # swapped and the shift and its out-of-view test mirrored, so here they are written once.
    right_shifted = coord - disp_left
    occ_mask_l = _occ_mask_one_view(right_shifted, right_shifted <= 0.0, disp_left, disp_right)
    left_shifted = coord + disp_right
    occ_mask_r = _occ_mask_one_view(left_shifted, left_shifted >= w, disp_right, disp_left)
    return occ_mask_l, occ_mask_r


def _occ_mask_one_view(shifted, occ_mask, disp_src, disp_tgt):
    """One view's half of find_occ_mask: `occ_mask` (the shifted column is out of view) or a
    wrong match, the other view's disparity at the truncated column more than 1 px off, unless
    either disparity is <= 0. `shifted` is overwritten."""
    shifted[occ_mask] = 0
    shifted = shifted.astype(np.int64)
    disp_tgt_selected = np.take_along_axis(disp_tgt, shifted, axis=1)
    wrong_matches = np.abs(disp_tgt_selected - disp_src) > 1.0
    wrong_matches[disp_tgt_selected <= 0.0] = False
    wrong_matches[disp_src <= 0.0] = False
    return occ_mask | wrong_matches

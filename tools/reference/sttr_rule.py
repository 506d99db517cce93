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
    right_shifted = coord - disp_left
    occ_mask_l = right_shifted <= 0.0
    right_shifted[occ_mask_l] = 0
    right_shifted = right_shifted.astype(np.int64)
    disp_right_selected = np.take_along_axis(disp_right, right_shifted, axis=1)
    wrong_matches = np.abs(disp_right_selected - disp_left) > 1.0
    wrong_matches[disp_right_selected <= 0.0] = False
    wrong_matches[disp_left <= 0.0] = False
    occ_mask_l = occ_mask_l | wrong_matches
    left_shifted = coord + disp_right
    occ_mask_r = left_shifted >= w
    left_shifted[occ_mask_r] = 0
    left_shifted = left_shifted.astype(np.int64)
    disp_left_selected = np.take_along_axis(disp_left, left_shifted, axis=1)
    wrong_matches = np.abs(disp_left_selected - disp_right) > 1.0
    wrong_matches[disp_left_selected <= 0.0] = False
    wrong_matches[disp_right <= 0.0] = False
    occ_mask_r = occ_mask_r | wrong_matches
    return occ_mask_l, occ_mask_r

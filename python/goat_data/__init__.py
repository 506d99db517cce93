"""goat-data for Python: exact stereo readers, occlusion masks, GOAT's augmentations, the field's
metrics and goat-shards output, numpy in and out, inside PyTorch dataloaders.

Every function runs the goat-data Rust library (the same code as the ``goat-*`` tools) with the
GIL released. Arrays: disparity ``float32 [H, W]``, masks ``bool [H, W]`` (true = occluded),
images ``uint8 [H, W, 3]``. Pixels without ground truth are NaN in what this package returns
(``invalid="inf"`` or ``"zero"`` to choose otherwise) and may be NaN or inf in what it is given.
Errors raise :class:`GoatError` (a ``ValueError``) or ``OSError`` with the library's message,
which names the file and the offending value.
"""

import json as _json

import numpy as _np

from . import _native
from ._native import GoatError

__all__ = [
    "GoatError",
    "read_disparity",
    "write_disparity",
    "read_mask",
    "write_mask",
    "read_image",
    "decode_image",
    "occlusion",
    "labels",
    "epe",
    "bad",
    "kitti_d1",
    "middlebury_evaldisp",
    "occlusion_scores",
    "Augment",
    "LABELS",
    "StereoDataset",
    "StereoSampler",
    "collate",
    "scan",
    "read_sample",
    "Skipped",
]

#: The codes :func:`labels` returns.
LABELS = {0: "unknown", 1: "visible", 2: "occluded", 3: "out_of_view"}


def _f32(a):
    return _np.ascontiguousarray(a, dtype=_np.float32)


def _bool(a):
    return _np.ascontiguousarray(a, dtype=bool)


def read_disparity(path, scale=None, invalid="nan", family=None, encoding=None, fx=None,
                   baseline=None):
    """Reads a disparity file of any format goat-data knows (PFM, KITTI 16-bit PNG, scaled 8-bit
    PNG/PGM with ``scale``, NPY, EXR, Falling Things depth); returns ``(disp, format_name)``.

    ``family`` reads the file as that dataset's release stores it (``"sintel"``: RGB-packed;
    ``"instereo2k"``: /100; ``"crestereo"``: /32; ``"fsd"``: its RGB packing; ``"vkitti2"``,
    ``"fallingthings"``: depth, with ``fx``; ``"tartanair"``: depth, with ``fx`` and
    ``baseline``; ``"spring"``, ``"booster"``, ``"drivingstereo"``, ``"argoverse"``, ``"kitti"``);
    ``encoding`` names a manifest ``disp_format`` itself (``"png16"`` with ``scale``,
    ``"sintel-rgb"``, ``"fsd-rgb"``, ``"depth-npy"``, ...)."""
    return _native.read_disparity(str(path), scale, invalid, family, encoding, fx, baseline)


def write_disparity(path, disp):
    """Writes ``disp`` in the format of ``path``'s extension (``.pfm``, ``.png`` = KITTI 16-bit,
    ``.npy``, ``.exr``); NaN and inf are "no ground truth". Returns the format's name."""
    return _native.write_disparity(str(path), _f32(disp))


def read_mask(path):
    """Reads a mask (``.npy`` bool or 0/1, or a PNG where non-zero is true)."""
    return _native.read_mask(str(path))


def write_mask(path, mask):
    """Writes a mask as ``.npy`` bool (GOAT's) or 1-bit ``.png`` (STTR's), by extension."""
    _native.write_mask(str(path), _bool(mask))


def read_image(path):
    """Reads an image file as ``uint8 [H, W, 3]``."""
    return _native.read_image(str(path))


def decode_image(data):
    """Decodes PNG/JPEG/PPM bytes as ``uint8 [H, W, 3]``."""
    return _native.decode_image(bytes(data))


def occlusion(disp_left, disp_right, convention="sttr", threshold=None, rounding=None):
    """Occlusion masks ``(occ_left, occ_right)`` of both views by the left-right check, bit for
    bit what ``goat-occgen lr --convention CONVENTION`` writes. ``convention``: ``"sttr"``
    (STTR's and GOAT's ``find_occ_mask``) or ``"middlebury"``; ``threshold`` (px) and
    ``rounding`` (``"round"``, ``"floor"``, ``"bilinear"``) override the preset."""
    return _native.occlusion(_f32(disp_left), _f32(disp_right), convention, threshold, rounding)


def labels(disp_left, disp_right, convention="sttr", threshold=None, rounding=None):
    """The four-way labels of both views as ``uint8 [H, W]`` (:data:`LABELS`)."""
    return _native.labels(_f32(disp_left), _f32(disp_right), convention, threshold, rounding)


def epe(pred, gt):
    """Mean |pred - gt| over pixels with ground truth and a prediction (``None`` if none)."""
    return _native.epe(_f32(pred), _f32(gt))


def bad(pred, gt, threshold=3.0):
    """Percentage of those pixels with |pred - gt| > ``threshold``."""
    return _native.bad(_f32(pred), _f32(gt), threshold)


def kitti_d1(pred, gt):
    """KITTI 2015 D1-all in percent, as the devkit computes it (missing predictions filled by
    its background interpolation)."""
    return _native.kitti_d1(_f32(pred), _f32(gt))


def middlebury_evaldisp(pred, gt, max_disp, bad_threshold=2.0, mask=None, round=False):
    """MiddEval3 ``evaldisp``: a dict of ``bad``, ``invalid``, ``total_bad`` (percent),
    ``avg_err``, ``rms``. ``pred`` may be at 1/2 or 1/4 of ``gt``'s size; ``mask`` is a
    ``uint8`` mask (255 = evaluated, e.g. ``mask0nocc.png``)."""
    m = None if mask is None else _np.ascontiguousarray(mask, dtype=_np.uint8)
    return _native.middlebury_evaldisp(_f32(pred), _f32(gt), max_disp, bad_threshold, m, round)


def occlusion_scores(pred, truth, valid=None):
    """Precision, recall and IoU of a predicted occlusion mask (``goat-eval occ``)."""
    v = None if valid is None else _bool(valid)
    return _native.occlusion_scores(_bool(pred), _bool(truth), v)


class Augment:
    """GOAT's augmentations with a run seed: ``Augment(pipeline, seed).apply(sample, key)`` is
    what ``goat-augment`` and ``goat-shards --augment`` do to the sample of that key.

    ``pipeline``: a dict or JSON text in goat-augment's format, or ``None`` for GOAT's chain.
    ``sample``: a dict with ``left``, ``right`` (``uint8 [H, W, 3]``) and optionally ``disp``,
    ``disp_right`` (float32), ``occ``, ``occ_right`` (bool). Returns ``(new_sample, params)``,
    ``params`` one dict per op (what was drawn, or that it was skipped).
    """

    def __init__(self, pipeline=None, seed=0):
        if isinstance(pipeline, dict):
            pipeline = _json.dumps(pipeline)
        #: The pipeline's JSON (``None``: GOAT's chain), as :class:`StereoDataset` takes it.
        self.pipeline_json = pipeline
        self._native = _native.Augment(pipeline, seed)

    def apply(self, sample, key):
        s = {}
        for k in ("left", "right"):
            s[k] = _np.ascontiguousarray(sample[k], dtype=_np.uint8)
        for k in ("disp", "disp_right"):
            if sample.get(k) is not None:
                s[k] = _f32(sample[k])
        for k in ("occ", "occ_right"):
            if sample.get(k) is not None:
                s[k] = _bool(sample[k])
        out, params = self._native.apply(s, str(key))
        return out, _json.loads(params)


from .dataset import Skipped, StereoDataset, StereoSampler, collate, read_sample, scan  # noqa: E402

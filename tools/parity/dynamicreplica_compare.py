#!/usr/bin/env python3
"""Dynamic Replica depth PNGs read by the official reader (facebookresearch/dynamic_stereo's
`DynamicReplicaDataset`) against goat-data, on a goat-synth `dynamicreplica` tree
(docs/parity.md). Runs in the parity environment (it needs torch, OpenCV, Pillow, imageio,
torchvision), never in CI; dynamic_stereo and PyTorch3D's Python sources are fetched for the run,
never committed:

    mkdir -p /tmp/dsr/dynamic_stereo /tmp/p3d-src
    git --git-dir=<mirror of facebookresearch/dynamic_stereo> archive HEAD datasets evaluation \
        | tar -x -C /tmp/dsr/dynamic_stereo
    git --git-dir=<mirror of facebookresearch/pytorch3d> archive HEAD pytorch3d | tar -x -C /tmp/p3d-src
    goat-synth --out /tmp/pardr --layout dynamicreplica --count 3 --width 200 --height 96 \
        --max-disparity 40 --quiet
    PYTHONPATH=<goat_data> /work/venv-torch/bin/python tools/parity/dynamicreplica_compare.py \
        /tmp/dsr /tmp/p3d-src /tmp/pardr

Their reader: `DynamicReplicaDataset(root, split="train", sample_len=1)`
(datasets/dynamic_stereo_datasets.py) and its `__getitem__`, unmodified, for every Dynamic Replica
root in the tree (a directory with SPLIT/frame_annotations_SPLIT.jgz). It loads the annotations
with PyTorch3D's `load_dataclass` into `FrameAnnotation`s, reads depth as float16 bits in a 16-bit
PNG (`_load_16big_png_depth`), builds both views' `PerspectiveCameras` (`_get_pytorch3d_camera`),
takes `depth2disparity_scale` (evaluation/utils/eval_utils.py: fx of the left camera times
`T1.x - T2.x` of `opencv_from_cameras_projection`), sets `disp = scale / depth` (0 where depth <
1e-5), stores `-disp` as flow x, and `__getitem__` makes validity `|flow| < 512 and flow_x != 0`.
PyTorch3D is pure Python from its own repository (no PyPI wheel for this torch): only its
compiled extension `pytorch3d._C` is a stub (an attribute that raises if called; nothing on this
path calls it). Everything else, theirs and PyTorch3D's, runs as published.

Their `__init__` is first run on the tree as it is, and what it says is printed. A goat-synth tree
has `"mask": null` (their loader reads `framedata.mask.path` and asserts the file exists, so it
skips every such sequence) and one frame per sequence (the train split takes frames 0, 3, 6, ...
with a later frame after them, so none of a one-frame sequence). So it is run again on a view of
the tree: the same files through symlinks and an annotation file whose frames are the same except
`mask` (a placeholder PNG, never read on the train split) and `sequence_name` (one sequence a frame
position, the frame listed twice, so every left/right pair becomes a sample). Camera, image-size
and depth fields are checked to be unchanged.

Compares, per sample and view, their disparity (minus their flow x) and validity with
`goat_data.StereoDataset(tree, occlusion=None, invalid="nan")`'s `gt_disp` / `disp_right` (meta
files disp_left / disp_right), matched by the left image's path. Exits 1 when a difference exceeds
float32 rounding (their float32 path rounds about ten times: the camera's focal length, its NDC
round trip, T, T's difference, the product, the division; goat-data rounds once from float64; the
baseline's rounding scales by (|T_l| + |T_r|) / |b|), or when validity differs other than where
goat-data has a disparity of 512 or more (theirs is invalid there, by their `< 512`).
"""

import contextlib
import gzip
import io
import json
import logging
import os
import pathlib
import sys
import tempfile
import types

import numpy as np
from PIL import Image

import goat_data

EPS32 = 2.0 ** -24  # float32 unit roundoff
THEIR_ROUNDINGS = 10  # float32 roundings on their path (see the docstring), one more on ours


def their_module(dsr, p3d):
    """Imports dynamic_stereo.datasets.dynamic_stereo_datasets with PyTorch3D from source."""

    class CompiledStub(types.ModuleType):
        MAX_UINT = 2**32 - 1  # read at import by pulsar's renderer

        def __getattr__(self, name):
            if name.startswith("__"):
                raise AttributeError(name)

            def missing(*args, **kwargs):
                raise RuntimeError(f"pytorch3d._C.{name} is a stub: no compiled extension")

            return missing

    sys.modules["pytorch3d._C"] = CompiledStub("pytorch3d._C")
    sys.path[:0] = [str(p3d), str(dsr)]
    from dynamic_stereo.datasets import dynamic_stereo_datasets as mod

    return mod


def roots_of(tree):
    """(root, split) for each SPLIT/frame_annotations_SPLIT.jgz under the tree."""
    out = []
    for jgz in sorted(pathlib.Path(tree).rglob("frame_annotations_*.jgz")):
        split = jgz.name[len("frame_annotations_"):-len(".jgz")]
        if jgz.parent.name == split:
            out.append((jgz.parent.parent, split))
    return out


def build(mod, root, split):
    """Their __init__, its printed lines captured; (dataset or None, printed text)."""
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        try:
            ds = mod.DynamicReplicaDataset(root=str(root), split=split, sample_len=1)
        except AssertionError as e:
            print(f"AssertionError: {e}")
            ds = None
    return ds, text.getvalue()


def view_of(root, split, into):
    """A copy of `root` through symlinks with masks and one sequence per frame position."""
    src = pathlib.Path(root) / split
    dst = pathlib.Path(into) / split
    dst.mkdir(parents=True)
    ann = f"frame_annotations_{split}.jgz"
    for entry in src.iterdir():
        if entry.name != ann:
            (dst / entry.name).symlink_to(entry.resolve())
    with gzip.open(src / ann, "rt", encoding="utf8") as f:
        frames = json.load(f)
    kept = ("image", "depth", "viewpoint", "camera_name", "frame_number")
    position, out = {}, []
    for fr in frames:
        key = (fr["sequence_name"], fr.get("camera_name"))
        i = position[key] = position.get(key, -1) + 1
        new = dict(fr)
        new["sequence_name"] = f"{fr['sequence_name']}#{i}"
        if new.get("mask") is None:
            rel = f"goat-parity-masks/{fr['sequence_name']}/{fr.get('camera_name')}-{i:06d}.png"
            h, w = fr["image"]["size"]
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(np.full((h, w), 255, np.uint8)).save(dst / rel)
            new["mask"] = {"path": rel, "mass": None}
        assert all(new.get(k) == fr.get(k) for k in kept)
        out += [new, dict(new)]  # the train split samples frame 0 of a 2-frame sequence
    with gzip.open(dst / ann, "wt", encoding="utf8") as f:
        json.dump(out, f)
    return into


class Raise(logging.Handler):
    """Their __getitem__ swallows an exception and loads a random sample instead: refuse that."""

    def emit(self, record):
        if "Exception in loading sample" in record.getMessage():
            raise RuntimeError(record.getMessage())


def main(dsr, p3d, tree):
    mod = their_module(dsr, p3d)
    logging.getLogger().addHandler(Raise())
    ours_by_left = {}
    ds = goat_data.StereoDataset(tree, occlusion=None, invalid="nan")
    for i in range(len(ds)):
        s = ds[i]
        if s["meta"]["dataset"].split("/")[-1] == "dynamicreplica":
            ours_by_left[os.path.realpath(s["meta"]["files"]["left"])] = s
    files, pixels, worst, worst_px, mismatched, over512 = 0, 0, 0.0, 0.0, 0, 0
    unmatched = 0
    for root, split in roots_of(tree):
        theirs_ds, said = build(mod, root, split)
        if theirs_ds is None:
            said_short = "; ".join(sorted(set(said.strip().splitlines())))
            print(f"{root} ({split}) as written: their loader gives no sample: {said_short}")
            tmp = tempfile.TemporaryDirectory()
            theirs_ds, said = build(mod, view_of(root, split, tmp.name), split)
            if theirs_ds is None:
                print(f"{root}: still no sample on the view: {said.strip()}")
                return 1
        for idx, sample in enumerate(theirs_ds.sample_list):
            left = os.path.realpath(sample["image"]["left"][0])
            s = ours_by_left.pop(left, None)
            if s is None:
                print(f"{left}: their sample, none of goat-data's")
                unmatched += 1
                continue
            t = theirs_ds[idx]
            vl, vr = (sample["viewpoint"][c][0] for c in ("left", "right"))
            b = abs(vr.T[0] - vl.T[0])
            rel = EPS32 * (THEIR_ROUNDINGS + 1 + (abs(vl.T[0]) + abs(vr.T[0])) / b)
            for cam, (key, vkey, field) in enumerate(
                (("gt_disp", "valid", "disp_left"), ("disp_right", "valid_right", "disp_right"))
            ):
                theirs = -t["disp"][0, cam, 0].numpy().astype(np.float64)
                their_valid = t["valid_disp"][0, cam].numpy() > 0.5
                ours = s[key].astype(np.float64)
                our_valid = np.isfinite(ours) & s[vkey]
                big = our_valid & (ours >= 512)
                both = our_valid & their_valid
                allowed = (rel * np.abs(ours) + 1e-12)[both]
                err = np.abs(ours[both] - theirs[both])
                diff = float(err.max()) if both.any() else 0.0
                ratio = float((err / allowed).max()) if both.any() else 0.0
                disagree = int(((our_valid & ~big) != their_valid).sum())
                print(f"{s['meta']['files'][field]}: {int(both.sum())} pixels valid in both, "
                      f"max |goat-data - dynamic_stereo| {diff:.3g} px ({ratio:.3g} of allowed); "
                      f"validity disagrees on {disagree}, {int(big.sum())} at 512 or more")
                files += 1
                pixels += int(both.sum())
                worst, worst_px = max(worst, ratio), max(worst_px, diff)
                mismatched += disagree
                over512 += int(big.sum())
    for left in ours_by_left:
        print(f"{left}: goat-data's sample, none of theirs")
    print(f"{files} files, {pixels} pixels compared, max {worst_px:.3g} px ({worst:.3g} of "
          f"allowed), {mismatched} validity pixels differ ({over512} explained by < 512), "
          f"{unmatched + len(ours_by_left)} samples unmatched")
    ok = files and worst <= 1.0 and not mismatched and not unmatched and not ours_by_left
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))

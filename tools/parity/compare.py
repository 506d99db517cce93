#!/usr/bin/env python3
"""Compare goat-data's StereoDataset with what torchvision's stereo datasets returned.

A developer tool, not part of the goat-data package, its tests or CI. It reads the dump that
tools/parity/torchvision_dump.py wrote (DUMP/index.json and DUMP/<id>/<i>.npz) and, for every
config there, reads the same tree with ``goat_data.StereoDataset(..., invalid="nan",
occlusion=None)``:

    PYTHONPATH=<goat_data> /work/venv-torch/bin/python tools/parity/compare.py \
        --dump /work/parity/dump --work /work/parity/compare

The parity trees are assembled from symbolic links (tools/parity: make_trees.sh). goat-data's
scanner never walks a symbolic link (docs/safety.md), so a scan of such a tree finds nothing;
this is recorded per tree (``symlink_tree``). The comparison therefore scans a dereferenced
copy of each tree (WORK/trees/<tree>, rebuilt on every run: the same relative paths, the
files' bytes) and checks a second route on the original tree: a manifest (the copy's scan)
read with ``root=<tree>`` and ``allow_outside_root=True`` must give byte-identical samples.
Samples are matched by the resolved path of the left image (realpath of <tree>/<left>, the
same as torchvision's ``images_resolved[0]``).

Per matched sample: left and right pixels (exact), the left disparity where both libraries
have ground truth (max abs difference, max difference in float32 ulps, pixels not bit-equal),
validity (pixels where goat-data's ``valid`` differs from torchvision's valid mask, or, where
torchvision returns none, from ``isfinite(d) & d > 0``), the right disparity likewise (torchvision
reads it with its own ``_read_disparity`` on ``_disparities[i][1]``: it is not in the returned
tuple), and goat-data's own consistency (``valid == isfinite(gt_disp)``, ``invalid="zero"``
gives the same values with 0, ``goat_data.read_disparity`` of the same file gives ``gt_disp``).

Writes WORK/compare.json (sorted keys, no timestamps: the same inputs give the same bytes) and
prints a markdown table. Exit status 0 when every config was compared, 1 otherwise.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import warnings

import numpy as np

# What the datasets' own documentation says where the libraries differ (docs/datasets.md,
# docs/dataset-families.md and the sources they cite), per torchvision class.
NOTES = {
    "CarlaStereo": "tv's Carla layout is MiddEval3's file names (carla-highres/trainingF/<scene>/"
    "im0.png, disp0GT.pfm); ours reads it as middeval3 trainingF. tv keeps +inf (no valid mask); "
    "+inf = no ground truth in Middlebury PFMs (datasets.md, Encodings shared by 2014 and MiddEval3).",
    "Kitti2012Stereo": "tv reads disp_noc, ours disp_occ (devkit: both are ground truth, disp_occ "
    "also on occluded pixels); tv's values are float64 v/256 (cast to float32 exactly).",
    "Kitti2015Stereo": "tv takes disp_occ_1 as the right view's disparity: in the scene-flow devkit "
    "it is the next frame's (_11) left disparity (dataset-families.md, Decode traps); ours has no "
    "right disparity for KITTI. tv float64 v/256.",
    "Middlebury2014Stereo": "tv sets +inf to 0 and valid = d > 0; ours NaN and valid = finite.",
    "CREStereo": "both v/32 (CREStereo README); tv returns no mask (0 would be GT for it).",
    "FallingThingsStereo": "both d = fx*600/v (depth in 0.1 mm, 6 cm baseline); tv keeps +inf where "
    "depth is 0, ours NaN / valid False.",
    "SceneFlowStereo": "PFM, both views; tv abs(), ours as stored (the full release is positive).",
    "SintelStereo": "tv's valid = occlusions == 0 & outofframe == 0; ours = every pixel with ground "
    "truth: occluded pixels have a disparity (Sintel README; Decode traps "
    "'sintel_occlusion_is_not_invalidity'); the occlusion comes as occu_left instead.",
    "InStereo2k": "tv divides by 1024, the dataset's readme says /100 (0 invalid): ours /100 is the "
    "documented reading (pytorch/vision#7129).",
    "ETH3DStereo": "tv's valid = mask0nocc.astype(bool): occluded pixels (level 128) count as "
    "valid, as in ours (valid = finite disp0GT, +inf = no GT); ours reports them as occluded "
    "with occlusion='files' instead (IGEV's evaluation: valid & mask0nocc == 255). tv keeps +inf "
    "in the disparity.",
}

# What make_trees.sh put in a tree that is not the dataset's own (placeholders).
TREE_NOTES = {
    "kitti2015": "tree: disp_occ_1/X is a link to disp_occ_0/X (goat-synth writes no disp_occ_1)",
    "real-kitti2015": "tree: disp_occ_1/X is a link to disp_occ_0/X",
    "real-middeval3q": "tree: disp1.pfm is a link to disp0GT.pfm (left GT only), so the right "
    "disparity compared is the left map twice",
    "real-eth3d": "tree: mask0nocc.png is a stand-in (255 where disp0 finite), so tv's "
    "mask0nocc.astype(bool) finding cannot show",
    "real-carla": "tree: Middlebury Motorcycle-Q (MiddEval3 names) as a Carla scene",
}

# Expected ratio tv / ours of a known scale difference (InStereo2k: /1024 against /100).
KNOWN_SCALE = {"InStereo2k": 100.0 / 1024.0}

# goat_data.read_disparity(path, family=...) for the left disparity file of each class.
READ_FAMILY = {
    "Kitti2012Stereo": "kitti",
    "Kitti2015Stereo": "kitti",
    "CREStereo": "crestereo",
    "SintelStereo": "sintel",
    "InStereo2k": "instereo2k",
    "FallingThingsStereo": "fallingthings",
}


def in_scope(cls: str, kwargs: dict, rec: dict) -> bool:
    """Whether goat-data's record belongs to what the torchvision config reads (a SceneFlow
    tree holds three variants, torchvision reads one variant and pass per config)."""
    if cls == "SceneFlowStereo":
        want = {"FlyingThings3D": "flyingthings3d", "Monkaa": "monkaa", "Driving": "driving"}
        if rec["dataset"] != want[kwargs.get("variant", "FlyingThings3D")]:
            return False
        passes = {"clean": ["frames_cleanpass"], "final": ["frames_finalpass"],
                  "both": ["frames_cleanpass", "frames_finalpass"]}[kwargs.get("pass_name", "clean")]
        return any(f"/{p}/" in "/" + rec["left"] for p in passes)
    if cls == "SintelStereo":
        passes = {"clean": ["clean"], "final": ["final"],
                  "both": ["clean", "final"]}[kwargs.get("pass_name", "final")]
        return any(f"/{p}_left/" in "/" + rec["left"] for p in passes)
    if cls == "FallingThingsStereo":
        v = kwargs.get("variant", "single")
        return v == "both" or f"/{v}/" in "/" + rec["left"]
    if cls == "Middlebury2014Stereo":
        cal = kwargs.get("calibration", "perfect")
        scene = rec["left"].split("/")[-2]
        return cal in (None, "both") or scene.endswith("-" + cal)
    return True


def ordered(a: np.ndarray) -> np.ndarray:
    """float32 -> int64 with the order of the floats (ulp distance = difference)."""
    i = np.ascontiguousarray(a, dtype=np.float32).view(np.int32).astype(np.int64)
    return np.where(i < 0, -(i & 0x7FFFFFFF), i)


def disp_compare(ours: np.ndarray, ours_valid: np.ndarray, tv: np.ndarray,
                 tv_valid: np.ndarray, scale: float | None = None) -> dict:
    """Values where both have ground truth, and where their validity differs."""
    tv = tv.astype(np.float32)
    both = ours_valid & tv_valid & np.isfinite(ours) & np.isfinite(tv)
    n = int(both.sum())
    out: dict = {"both_gt": n}
    if ours.shape != tv.shape:
        return {"shape_ours": list(ours.shape), "shape_tv": list(tv.shape)}
    if n:
        a, b = ours[both], tv[both]
        out["max_abs"] = float(np.max(np.abs(a.astype(np.float64) - b.astype(np.float64))))
        out["max_ulp"] = int(np.max(np.abs(ordered(a) - ordered(b))))
        out["not_bit_equal"] = int(np.sum(a.view(np.int32) != b.view(np.int32)))
        out["tv_range"] = [float(b.min()), float(b.max())]
        out["ours_range"] = [float(a.min()), float(a.max())]
        if scale is not None:
            s = (a.astype(np.float64) * scale).astype(np.float32)
            out["scaled"] = {
                "factor": scale,
                "max_abs": float(np.max(np.abs(s.astype(np.float64) - b))),
                "max_ulp": int(np.max(np.abs(ordered(s) - ordered(b)))),
            }
    out["valid_diff"] = int(np.sum(ours_valid != tv_valid))
    out["valid_ours_only"] = int(np.sum(ours_valid & ~tv_valid))
    out["valid_tv_only"] = int(np.sum(tv_valid & ~ours_valid))
    out["valid_ours"] = int(ours_valid.sum())
    out["valid_tv"] = int(tv_valid.sum())
    # where ours has no ground truth: what torchvision returns there
    none = ~ours_valid
    out["tv_values_where_ours_none"] = {
        "zero": int(np.sum(none & (tv == 0))),
        "posinf": int(np.sum(none & np.isposinf(tv))),
        "nan": int(np.sum(none & np.isnan(tv))),
        "finite_nonzero": int(np.sum(none & np.isfinite(tv) & (tv != 0))),
    }
    return out


def class_extra(cls, o, z, rec, s, tree_root) -> dict:
    """Explanations of a difference that the class's documentation predicts."""
    from PIL import Image

    out: dict = {}
    if not (o["img_left"].shape == z["left"].shape and np.array_equal(o["img_left"], z["left"])):
        d = np.abs(o["img_left"].astype(np.int16) - z["left"].astype(np.int16))
        out["left_channel_values_differing"] = int((d > 0).sum())
        out["left_channel_values"] = int(d.size)
        out["left_max_level_diff"] = int(d.max())
    if cls == "FallingThingsStereo":
        # the exact value fx*600/v, correctly rounded to float32: who is closer
        v = np.asarray(Image.open(s["disparities_resolved"][0])).astype(np.float64)
        with np.errstate(divide="ignore"):
            ref = (rec["fx"] * 600.0 / v).astype(np.float32)
        m = (v > 0) & np.isfinite(o["gt_disp"])
        out["ours_correctly_rounded"] = float(np.mean(o["gt_disp"][m] == ref[m]))
        out["tv_correctly_rounded"] = float(np.mean(z["disparity"][m] == ref[m]))
    if cls == "SintelStereo":
        p = s["disparities_resolved"][0].split(os.sep)
        occ = np.asarray(Image.open(os.sep.join(p[:-3] + ["occlusions"] + p[-2:]))) != 0
        oof = np.asarray(Image.open(os.sep.join(p[:-3] + ["outofframe"] + p[-2:]))) != 0
        ov = o.get("valid", np.isfinite(o["gt_disp"]))
        tvv = z["valid"]
        out["ours_only_valid_explained_by_occ_or_outofframe"] = int(np.sum(ov & ~tvv & (occ | oof)))
        out["ours_only_valid_unexplained"] = int(np.sum(ov & ~tvv & ~(occ | oof)))
    if cls == "ETH3DStereo":
        mp = os.path.join(os.path.dirname(s["disparities"][0]), "mask0nocc.png")
        mk = np.asarray(Image.open(mp))
        lv, ct = np.unique(mk, return_counts=True)
        out["mask0nocc_levels"] = {str(int(a)): int(b) for a, b in zip(lv, ct)}
        out["tv_valid_not_255"] = int(np.sum(z["valid"] & (mk != 255)))
    if cls == "Kitti2012Stereo" and "disp_occ" in rec.get("disp_left", ""):
        noc = np.asarray(Image.open(s["disparities_resolved"][0])) > 0
        occ = np.asarray(Image.open(os.path.realpath(os.path.join(tree_root, rec["disp_left"])))) > 0
        out["in_disp_occ_not_disp_noc"] = int(np.sum(occ & ~noc))
    return out


def tv_rule(disp: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, str]:
    if valid is not None:
        return valid.astype(bool), "tv mask"
    with np.errstate(invalid="ignore"):
        return np.isfinite(disp) & (disp > 0), "isfinite & >0"


def materialise(src: str, dst: str) -> None:
    """A dereferenced copy of the tree (symlinks followed), rebuilt from scratch."""
    if os.path.lexists(dst):
        shutil.rmtree(dst)
    shutil.copytree(src, dst, symlinks=False)


def scan_quiet(root: str, goat_data):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            recs = goat_data.scan(root)
            err = None
        except Exception as e:  # noqa: BLE001
            recs, err = [], f"{type(e).__name__}: {e}"
    outside = sorted(str(w.message).split(":")[0] for w in caught)
    return recs, outside, err


def same_sample(a: dict, b: dict) -> list[str]:
    """Keys whose arrays differ between two samples (NaN = NaN)."""
    bad = []
    for k in sorted(set(a) | set(b)):
        if k == "meta":
            continue
        if k not in a or k not in b:
            bad.append(k)
            continue
        x, y = a[k], b[k]
        if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
            bad.append(k)
    return bad


def compare_config(cfg: dict, dump: str, work: str, goat_data, tv_datasets) -> dict:
    cid, cls, kwargs, tree_root = cfg["id"], cfg["class"], cfg["kwargs"], cfg["root"]
    copy_root = os.path.join(work, "trees", cfg["tree"])
    res: dict = {"id": cid, "class": cls, "kwargs": kwargs, "tree": cfg["tree"],
                 "tree_root": tree_root, "copy_root": copy_root, "tv_count": cfg["count"]}
    if cfg.get("error"):
        res["error"] = "torchvision: " + cfg["error"]
        return res

    # 1. the symlinked tree itself
    recs, outside, err = scan_quiet(tree_root, goat_data)
    res["symlink_tree"] = {"found": len(recs), "links_outside_root": len(outside),
                           "first_outside": outside[:3], "error": err}

    # 2. the dereferenced copy
    recs, outside, err = scan_quiet(copy_root, goat_data)
    res["copy_scan"] = {"found": len(recs), "error": err,
                        "datasets": sorted({f"{r['dataset']}/{r.get('split')}" for r in recs})}
    scope = [(i, r) for i, r in enumerate(recs) if in_scope(cls, kwargs, r)]
    res["ours_count"] = len(scope)
    if not recs:
        res["error"] = f"goat-data found no sample in {copy_root}: {err}"
        return res
    ds = goat_data.StereoDataset(copy_root, invalid="nan", occlusion=None)
    ds0 = goat_data.StereoDataset(copy_root, invalid="zero", occlusion=None)
    keys = ds.keys()
    assert keys == [r["key"] for r in recs], "StereoDataset order differs from scan order"

    # 3. the manifest route on the original (symlinked) tree
    with tempfile.TemporaryDirectory() as d:
        man = os.path.join(d, "manifest.jsonl")
        with open(man, "w") as f:
            for r in recs:
                f.write(json.dumps(r, sort_keys=True) + "\n")
        try:
            dsm = goat_data.StereoDataset(man, root=tree_root, invalid="nan", occlusion=None,
                                          allow_outside_root=True)
            mism = [keys[i] for i in range(len(ds)) if same_sample(ds[i], dsm[i])]
            res["manifest_route"] = {"samples": len(dsm), "differ": mism}
        except Exception as e:  # noqa: BLE001
            res["manifest_route"] = {"error": f"{type(e).__name__}: {e}"}

    # torchvision dataset object (for the right disparity, not in the returned tuple)
    try:
        tvds = getattr(tv_datasets, cls)(tree_root, **kwargs)
    except Exception as e:  # noqa: BLE001
        tvds = None
        res["tv_rebuild_error"] = f"{type(e).__name__}: {e}"

    # occlusion="files": the masks the dataset ships, against the mask file's levels
    has_mask = any(r.get("nocc_left") or r.get("occ_left") for _, r in scope)
    dsf = None
    if has_mask:
        try:
            dsf = goat_data.StereoDataset(copy_root, invalid="nan", occlusion="files")
        except Exception as e:  # noqa: BLE001
            res["occlusion_files_error"] = f"{type(e).__name__}: {e}"

    by_left = {}
    for i, r in scope:
        by_left[os.path.realpath(os.path.join(tree_root, r["left"]))] = (i, r)
    samples = []
    matched_ours = set()
    for s in cfg["samples"]:
        left_res = s["images_resolved"][0]
        ent = {"tv_index": s["index"], "tv_left": s["images"][0]}
        if left_res not in by_left:
            ent["matched"] = False
            samples.append(ent)
            continue
        i, rec = by_left[left_res]
        matched_ours.add(i)
        ent.update(matched=True, ours_index=i, key=rec["key"])
        z = np.load(os.path.join(dump, cid, s["file"]))
        o = ds[i]
        o0 = ds0[i]
        files = o["meta"]["files"]
        ent["right_same_file"] = os.path.realpath(os.path.join(tree_root, rec["right"])) == \
            s["images_resolved"][1]
        ent["disp_same_file"] = (
            rec.get("disp_left") is not None and s["disparities_resolved"][0] is not None
            and os.path.realpath(os.path.join(tree_root, rec["disp_left"]))
            == s["disparities_resolved"][0])
        if not ent["disp_same_file"]:
            ent["disp_files"] = {"ours": rec.get("disp_left"), "tv": s["disparities"][0]}
        for k, ok in (("left", "img_left"), ("right", "img_right")):
            a, b = o[ok], z[k]
            ent[f"{k}_equal"] = bool(a.shape == b.shape and np.array_equal(a, b))
            if not ent[f"{k}_equal"]:
                ent[f"{k}_diff"] = ({"shape_ours": list(a.shape), "shape_tv": list(b.shape)}
                                    if a.shape != b.shape else
                                    {"pixels": int(np.any(a != b, axis=-1).sum()),
                                     "max": int(np.abs(a.astype(int) - b).max())})
        # left disparity
        ov = o.get("valid")
        ent["ours_has_valid"] = ov is not None
        if ov is None:
            ov = np.isfinite(o["gt_disp"])
        cons = {"valid_vs_finite": int(np.sum(ov != np.isfinite(o["gt_disp"])))}
        z0 = np.where(np.isfinite(o["gt_disp"]), o["gt_disp"], 0).astype(np.float32)
        cons["invalid_zero_differs"] = int(np.sum(z0.view(np.int32) != o0["gt_disp"].view(np.int32)))
        fam = READ_FAMILY.get(cls)
        try:
            extra = {"fx": rec["fx"]} if fam == "fallingthings" else {}
            rd, fmt = goat_data.read_disparity(str(files["disp_left"]), family=fam, **extra)
            cons["read_disparity_format"] = fmt
            cons["read_disparity_differs"] = int(np.sum(
                ~((rd == o["gt_disp"]) | (np.isnan(rd) & np.isnan(o["gt_disp"])))))
        except Exception as e:  # noqa: BLE001
            cons["read_disparity_error"] = f"{type(e).__name__}: {e}"
        ent["ours_consistency"] = cons
        if "disparity" in z.files:
            tvv, rule = tv_rule(z["disparity"], z["valid"] if "valid" in z.files else None)
            ent["tv_valid_rule"] = rule
            ent["disp"] = disp_compare(o["gt_disp"], ov, z["disparity"], tvv, KNOWN_SCALE.get(cls))
            ent["tv_dtype"] = s.get("disparity_returned_dtype", s.get("disparity_dtype"))  # older dumps
            ent["tv_float32_cast_exact"] = s.get("disparity_float32_cast_exact")
        if "disp" in ent and "max_abs" in ent["disp"]:
            ent["extra"] = class_extra(cls, o, z, rec, s, tree_root)
        if dsf is not None and (rec.get("nocc_left") or rec.get("occ_left")):
            from PIL import Image

            name = "nocc_left" if rec.get("nocc_left") else "occ_left"
            try:
                of = dsf[i]
                mk = np.asarray(Image.open(os.path.join(copy_root, rec[name])))
                occ = of.get("occu_left")
                ent["occlusion_files"] = {
                    "mask": name, "source": of["meta"]["occlusion"],
                    "occu_left_by_level": None if occ is None else {
                        str(int(lv)): [int(np.sum(occ & (mk == lv))), int(np.sum(mk == lv))]
                        for lv in np.unique(mk)},
                }
            except Exception as e:  # noqa: BLE001
                ent["occlusion_files"] = {"error": f"{type(e).__name__}: {e}"}
        # right disparity: torchvision reads it (for its transforms) but does not return it
        if tvds is not None and s["disparities"][1] is not None:
            try:
                rd, rv = tvds._read_disparity(tvds._disparities[s["index"]][1])
                rd = np.asarray(rd)
                rd = rd[0] if rd.ndim == 3 else rd
                tvv, rule = tv_rule(rd, None if rv is None else np.asarray(rv))
                ent["tv_right_file"] = s["disparities_resolved"][1]
                if "disp_right" in o:
                    orv = o.get("valid_right")
                    if orv is None:
                        orv = np.isfinite(o["disp_right"])
                    ent["disp_right"] = disp_compare(o["disp_right"], orv, rd, tvv,
                                                     KNOWN_SCALE.get(cls))
                    ent["disp_right"]["same_file"] = os.path.realpath(
                        os.path.join(tree_root, rec["disp_right"])) == s["disparities_resolved"][1]
                else:
                    ent["disp_right"] = {"ours": None, "tv_valid": int(tvv.sum())}
            except Exception as e:  # noqa: BLE001
                ent["disp_right"] = {"tv_error": f"{type(e).__name__}: {e}"}
        samples.append(ent)
    res["samples"] = samples
    res["matched"] = sum(1 for e in samples if e["matched"])
    res["ours_unmatched"] = [r["key"] for i, r in scope if i not in matched_ours]
    res["tv_unmatched"] = [e["tv_left"] for e in samples if not e["matched"]]
    return res


def fmt_float(x) -> str:
    if x is None:
        return "-"
    if x == 0:
        return "0"
    return f"{x:.3g}"


def summarise(res: dict) -> dict:
    """One table row."""
    row = {"class": res["class"], "tree": res["tree"], "id": res["id"]}
    v = res.get("kwargs", {}).get("variant")
    if res["class"] == "SceneFlowStereo" and v:
        row["class"] = f"SceneFlowStereo ({v})"
    if "error" in res and "samples" not in res:
        row.update(samples=f"{res['tv_count']} / {res.get('ours_count', 0)} / 0",
                   images="-", disp="-", valid="-", notes=res["error"])
        return row
    m = [e for e in res["samples"] if e["matched"]]
    row["samples"] = f"{res['tv_count']} / {res['ours_count']} / {res['matched']}"
    eq = sum(e["left_equal"] and e["right_equal"] for e in m)
    row["images"] = f"{eq}/{len(m)}"
    d = [e["disp"] for e in m if "disp" in e and "max_abs" in e["disp"]]
    if d:
        ma = max(x["max_abs"] for x in d)
        mu = max(x["max_ulp"] for x in d)
        row["disp"] = f"{fmt_float(ma)} ({mu} ulp)"
        sc = [x["scaled"] for x in d if "scaled" in x]
        if sc:
            row["disp"] += (f"; ours*{sc[0]['factor']:.6g}: {fmt_float(max(x['max_abs'] for x in sc))}"
                            f" ({max(x['max_ulp'] for x in sc)} ulp)")
    else:
        row["disp"] = "-"
    vd = [e["disp"] for e in m if "disp" in e]
    if vd:
        tot = sum(x["valid_diff"] for x in vd)
        oo = sum(x["valid_ours_only"] for x in vd)
        to = sum(x["valid_tv_only"] for x in vd)
        rules = sorted({e.get("tv_valid_rule") for e in m if "disp" in e})
        row["valid"] = f"{tot} (ours-only {oo}, tv-only {to}; tv: {', '.join(rules)})"
    else:
        row["valid"] = "-"
    notes = []
    st = res["symlink_tree"]
    notes.append(f"symlinked tree: {st['found']} found ({st['links_outside_root']} links outside root)")
    mr = res.get("manifest_route", {})
    if "error" in mr:
        notes.append(f"manifest route: {mr['error']}")
    elif mr.get("differ"):
        notes.append(f"manifest route differs: {mr['differ']}")
    else:
        notes.append("manifest+allow_outside_root on tree: identical")
    notes.append("ours: " + ", ".join(res["copy_scan"]["datasets"]))
    files = [e for e in m if not e["disp_same_file"]]
    if files:
        f0 = files[0]["disp_files"]
        notes.append(f"left disparity file differs: ours {f0['ours']}, tv {f0['tv']}")
    rights = [e["disp_right"] for e in m if "disp_right" in e]
    if rights:
        if any("tv_error" in r for r in rights):
            notes.append("tv right: " + next(r["tv_error"] for r in rights if "tv_error" in r))
        elif all(r.get("ours") is None and "both_gt" not in r for r in rights):
            notes.append("right disp: tv reads one, ours none")
        else:
            rr = [r for r in rights if "max_abs" in r]
            if rr:
                notes.append(
                    f"right disp max diff {fmt_float(max(r['max_abs'] for r in rr))} "
                    f"({max(r['max_ulp'] for r in rr)} ulp), valid diff "
                    f"{sum(r['valid_diff'] for r in rights if 'valid_diff' in r)}")
    inf = sum(e["disp"]["tv_values_where_ours_none"]["posinf"] for e in m if "disp" in e)
    if inf:
        notes.append(f"tv returns +inf at {inf} px where ours has no GT (NaN, valid False)")
    ex = [e.get("extra", {}) for e in m]

    def having(key):
        return [x for x in ex if key in x]

    def tot(xs, key):
        return sum(x[key] for x in xs)

    if jd := having("left_channel_values_differing"):
        notes.append(f"left JPEG decode: {tot(jd, 'left_channel_values_differing')} of "
                     f"{tot(jd, 'left_channel_values')} channel values differ, max "
                     f"{max(x['left_max_level_diff'] for x in jd)} levels (zune-jpeg vs PIL/libjpeg-turbo)")
    if fr := having("ours_correctly_rounded"):
        notes.append(f"correctly rounded fx*600/v: ours {min(x['ours_correctly_rounded'] for x in fr):.4f}, "
                     f"tv {min(x['tv_correctly_rounded'] for x in fr):.4f} (tv divides in float32)")
    if si := having("ours_only_valid_unexplained"):
        notes.append(f"ours-only valid explained by occlusions|outofframe: "
                     f"{tot(si, 'ours_only_valid_explained_by_occ_or_outofframe')}, unexplained "
                     f"{tot(si, 'ours_only_valid_unexplained')}")
    if et := having("mask0nocc_levels"):
        lv = {}
        for x in et:
            for k, c in x["mask0nocc_levels"].items():
                lv[k] = lv.get(k, 0) + c
        notes.append(f"mask0nocc levels {lv}; tv valid where mask != 255: {tot(et, 'tv_valid_not_255')}")
    oc = [e["occlusion_files"] for e in m if "occlusion_files" in e]
    if oc:
        if any("error" in x for x in oc):
            notes.append("occlusion='files': " + next(x["error"] for x in oc if "error" in x))
        else:
            lv: dict = {}
            for x in oc:
                for k, (a, b) in (x["occu_left_by_level"] or {}).items():
                    t = lv.setdefault(k, [0, 0])
                    t[0] += a
                    t[1] += b
            notes.append(f"occlusion='files' ({oc[0]['mask']}, source {oc[0]['source']}): "
                         "occu_left true / pixels per mask level "
                         + ", ".join(f"{k}: {a}/{b}" for k, (a, b) in sorted(lv.items(), key=lambda t: int(t[0]))))
    if ko := having("in_disp_occ_not_disp_noc"):
        notes.append(f"pixels in disp_occ not in disp_noc: {tot(ko, 'in_disp_occ_not_disp_noc')}")
    rf = sorted({os.path.relpath(e["tv_right_file"], "/work") for e in m
                 if "tv_right_file" in e and e.get("disp_right", {}).get("ours", 1) is None})
    if rf:
        notes.append(f"tv's right disparity resolves to {rf[0]}" + (" ..." if len(rf) > 1 else ""))
    bad = []
    for e in m:
        c = e["ours_consistency"]
        if c["valid_vs_finite"] or c["invalid_zero_differs"] or c.get("read_disparity_differs") \
                or "read_disparity_error" in c:
            bad.append(f"{e['key']}: {c}")
    if bad:
        notes.append("OURS INCONSISTENT: " + "; ".join(bad))
    if res["ours_unmatched"]:
        notes.append(f"ours only: {res['ours_unmatched']}")
    if res["tv_unmatched"]:
        notes.append(f"tv only: {res['tv_unmatched']}")
    notes.append(TREE_NOTES.get(res["tree"], ""))
    notes.append(NOTES.get(res["class"], ""))
    row["notes"] = "; ".join(n for n in notes if n)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dump", default="/work/parity/dump")
    ap.add_argument("--work", default="/work/parity/compare",
                    help="folder for the dereferenced tree copies and compare.json")
    ap.add_argument("--only", nargs="*", default=None, help="config ids")
    args = ap.parse_args(argv)

    import goat_data
    import torchvision
    from torchvision import datasets as tv_datasets

    with open(os.path.join(args.dump, "index.json")) as f:
        index = json.load(f)
    configs = [c for c in index["configs"] if args.only is None or c["id"] in args.only]
    os.makedirs(args.work, exist_ok=True)
    for tree in sorted({c["tree"] for c in configs}):
        src = next(c["root"] for c in configs if c["tree"] == tree)
        materialise(src, os.path.join(args.work, "trees", tree))

    results = []
    ok = True
    for cfg in configs:
        try:
            r = compare_config(cfg, args.dump, args.work, goat_data, tv_datasets)
        except Exception as e:  # noqa: BLE001
            import traceback
            r = {"id": cfg["id"], "class": cfg["class"], "tree": cfg["tree"],
                 "tv_count": cfg.get("count", 0),
                 "error": f"compare crashed: {type(e).__name__}: {e}",
                 "traceback": traceback.format_exc()}
        if "samples" not in r or r.get("matched", 0) == 0:
            ok = False
        results.append(r)

    out = {
        "tool": "tools/parity/compare.py",
        "dump": os.path.abspath(args.dump),
        "versions": {"torchvision": torchvision.__version__, "numpy": np.__version__,
                     "torchvision_dump": index.get("versions")},
        "configs": results,
        "table": [summarise(r) for r in results],
    }
    with open(os.path.join(args.work, "compare.json"), "w") as f:
        json.dump(out, f, indent=1, sort_keys=True, default=str)
        f.write("\n")

    print("| class | tree | samples (tv / ours / matched) | images equal | disparity max diff "
          "| valid differences | notes |")
    print("|---|---|---|---|---|---|---|")
    for row in out["table"]:
        print(f"| {row['class']} | {row['tree']} | {row['samples']} | {row['images']} | "
              f"{row['disp']} | {row['valid']} | {row['notes']} |")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

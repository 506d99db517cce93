#!/usr/bin/env python3
"""Writes manifests/*.jsonl: the public splits, as goat-manifest entries (format v1).

Facts (docs/datasets.md; docs/goat.md, File lists): KITTI 2015 training = 200 frames 000000_10 ..
000199_10, and GOAT's 20-frame validation split (KITTI_2015_val.txt); KITTI 2012 training = 194
frames; MiddEval3's 15 training scenes at F, H and Q resolution; ETH3D two-view's 27 training
scenes (GOAT's ETH3D.list + ETH3D_val.list). Paths are relative to each dataset's root as
distributed.

    python3 tools/make_split_manifests.py
"""
import json
import pathlib

OUT = pathlib.Path(__file__).resolve().parent.parent / "manifests"

KITTI15_VAL = [1, 6, 26, 38, 43, 49, 67, 81, 89, 109, 122, 129, 132, 141, 152, 159, 171, 179, 184, 187]
MIDDEVAL3 = ["Adirondack", "ArtL", "Jadeplant", "Motorcycle", "MotorcycleE", "Piano", "PianoL", "Pipes",
             "Playroom", "Playtable", "PlaytableP", "Recycle", "Shelves", "Teddy", "Vintage"]
ETH3D = ["delivery_area_1l", "delivery_area_1s", "delivery_area_2l", "delivery_area_2s", "delivery_area_3l",
         "delivery_area_3s", "electro_1l", "electro_1s", "electro_2l", "electro_2s", "electro_3l", "electro_3s",
         "facade_1s", "forest_1s", "forest_2s", "playground_1l", "playground_1s", "playground_2l",
         "playground_2s", "playground_3l", "playground_3s", "terrace_1s", "terrace_2s", "terrains_1l",
         "terrains_1s", "terrains_2l", "terrains_2s"]


def entry(dataset, split, left, right, **extra):
    e = {"v": 1, "key": left.rsplit(".", 1)[0], "dataset": dataset, "split": split, "left": left, "right": right}
    e.update(extra)
    return e


def write(name, entries):
    entries = sorted(entries, key=lambda e: e["key"])
    with open(OUT / name, "w") as f:
        for e in entries:
            f.write(json.dumps(e, separators=(",", ":")) + "\n")
    print(f"{name}: {len(entries)}")


def kitti15(i):
    n = f"{i:06d}_10.png"
    return entry("kitti2015", "training", f"training/image_2/{n}", f"training/image_3/{n}",
                 disp_left=f"training/disp_occ_0/{n}", disp_format="kitti-png")


def main():
    OUT.mkdir(exist_ok=True)
    write("kitti2015-training.jsonl", [kitti15(i) for i in range(200)])
    write("kitti2015-goat-train180.jsonl", [kitti15(i) for i in range(200) if i not in KITTI15_VAL])
    write("kitti2015-goat-val20.jsonl", [kitti15(i) for i in KITTI15_VAL])
    write("kitti2012-training.jsonl", [
        entry("kitti2012", "training", f"training/colored_0/{i:06d}_10.png", f"training/colored_1/{i:06d}_10.png",
              disp_left=f"training/disp_occ/{i:06d}_10.png", disp_format="kitti-png") for i in range(194)])
    for res in "FHQ":
        write(f"middeval3-training{res}.jsonl", [
            entry("middeval3", f"training{res}", f"training{res}/{s}/im0.png", f"training{res}/{s}/im1.png",
                  disp_left=f"training{res}/{s}/disp0GT.pfm", nocc_left=f"training{res}/{s}/mask0nocc.png",
                  calib=f"training{res}/{s}/calib.txt") for s in MIDDEVAL3])
    write("eth3d-two-view-training.jsonl", [
        entry("eth3d", "two_view_training", f"two_view_training/{s}/im0.png", f"two_view_training/{s}/im1.png",
              disp_left=f"two_view_training_gt/{s}/disp0GT.pfm", nocc_left=f"two_view_training_gt/{s}/mask0nocc.png",
              calib=f"two_view_training/{s}/calib.txt") for s in ETH3D])


if __name__ == "__main__":
    main()

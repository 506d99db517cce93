#!/usr/bin/env python3
"""DataLoader checks of goat_data.StereoDataset / StereoSampler / collate with PyTorch.

A developer tool, not part of the goat-data package, its tests or CI (it needs torch):

    target/debug/goat-synth --out /tmp/dlsynth --count 8 --width 160 --height 96 \
        --max-disparity 30 --seed 5 --quiet
    PYTHONPATH=<goat_data> /work/venv-torch/bin/python tools/parity/dataloader_check.py \
        --root /tmp/dlsynth/sceneflow [--out result.json]

Every run is its own child process (this script with --child), killed after --timeout
seconds, so a hang is reported, not waited on. A run reads 2 epochs through
``DataLoader(ds, batch_size=2, sampler=StereoSampler(ds, seed=1), collate_fn=goat_data.collate,
num_workers=W)`` (``sampler.set_epoch(e)`` before each; ``persistent_workers=True`` and the
DataLoader's own ``timeout`` for W > 0) with ``crop=(64, 96)`` and GOAT's augmentation chain
without its final 320x640 crop (chromatic, vertical offset, vertical flip, asymmetric mask),
and digests every batch (sha256 of each tensor's dtype, shape and bytes; the meta's keys,
epochs, indices and drawn augmentation). Runs: W = 0, 2, 4; fork and spawn for W > 0; W = 0
with threads=2; and fork after the parent has already read a batch with ``__getitems__`` on
threads=2 (the Rust thread pool started before the fork).

Checks: every sample read exactly once per epoch; every run's batches byte-identical to
W = 0's for the same epoch; the two epochs differ; no run hangs or fails.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time

# GOAT's chain (docs/tools/goat-augment.md) without its final random_crop 320x640, which is
# larger than these 96x160 samples; the dataset's crop=(64, 96) is the last op instead. The
# asymmetric mask's size is scaled to the small images.
PIPELINE = {"ops": [
    {"op": "chromatic", "prob": 1.0, "brightness": [0.8, 1.2], "contrast": [0.8, 1.2],
     "gamma": [0.8, 1.2], "asymmetric_prob": 0.2},
    {"op": "vertical_offset", "prob": 0.5, "range": [-2, 2]},
    {"op": "vertical_flip", "prob": 0.09},
    {"op": "asymmetric_mask", "prob": 0.5, "min_size": [10, 10], "max_size": [40, 30],
     "max_count": 1, "update_occlusion": True},
]}
EPOCHS = 2
BATCH = 2


def digest_batch(batch) -> dict:
    import torch

    arrays, shapes = {}, {}
    for k in sorted(batch):
        v = batch[k]
        if isinstance(v, torch.Tensor):
            a = v.numpy()
            h = hashlib.sha256()
            h.update(f"{a.dtype}{a.shape}".encode())
            h.update(a.tobytes())
            arrays[k] = h.hexdigest()[:16]
            shapes[k] = f"{a.dtype}{list(a.shape)}"
    meta = [{"key": m["key"], "epoch": m["epoch"], "index": m["index"],
             "augmentation": m["augmentation"]} for m in batch["meta"]]
    h = hashlib.sha256(json.dumps(meta, sort_keys=True, default=str).encode())
    applied = sorted(f"{op['op']}" for m in meta for op in m["augmentation"]
                     if op.get("applied", True))
    return {"arrays": arrays, "shapes": shapes, "applied": applied, "meta": h.hexdigest()[:16],
            "samples": [[m["epoch"], m["index"], m["key"]] for m in meta],
            "skipped": len(batch["skipped"])}


def child(cfg: dict) -> dict:
    import torch
    import goat_data

    torch.set_num_threads(1)
    ds = goat_data.StereoDataset(cfg["root"], crop=(64, 96), augment=goat_data.Augment(PIPELINE),
                                 seed=7, threads=cfg.get("threads", 1))
    out: dict = {"len": len(ds)}
    if cfg.get("prefetch_threads"):
        # the parent reads a batch on the Rust thread pool before the workers are forked
        t = goat_data.StereoDataset(cfg["root"], crop=(64, 96),
                                    augment=goat_data.Augment(PIPELINE), seed=7,
                                    threads=cfg["prefetch_threads"])
        got = t.__getitems__([(0, i) for i in range(len(t))])
        out["prefetched"] = len(got)
        ds = t  # the workers are forked from this dataset (threads=2, pool started)
    sampler = goat_data.StereoSampler(ds, seed=1)
    w = cfg["workers"]
    kw = {}
    if w > 0:
        kw = {"multiprocessing_context": cfg["context"], "persistent_workers": True,
              "timeout": cfg["loader_timeout"]}
    loader = torch.utils.data.DataLoader(ds, batch_size=BATCH, sampler=sampler,
                                         collate_fn=goat_data.collate, num_workers=w, **kw)
    epochs = []
    for e in range(EPOCHS):
        sampler.set_epoch(e)
        t0 = time.perf_counter()
        batches = [digest_batch(b) for b in loader]
        epochs.append({"batches": batches, "seconds": round(time.perf_counter() - t0, 3)})
    out["epochs"] = epochs
    return out


RUNS = [
    {"name": "W0", "workers": 0},
    {"name": "W0-threads2", "workers": 0, "threads": 2},
    {"name": "W2-fork", "workers": 2, "context": "fork"},
    {"name": "W2-spawn", "workers": 2, "context": "spawn"},
    {"name": "W4-fork", "workers": 4, "context": "fork"},
    {"name": "W4-spawn", "workers": 4, "context": "spawn"},
    {"name": "W2-fork-after-threads2", "workers": 2, "context": "fork", "prefetch_threads": 2},
    {"name": "W4-fork-after-threads2", "workers": 4, "context": "fork", "prefetch_threads": 2},
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default="/tmp/dlsynth/sceneflow")
    ap.add_argument("--timeout", type=int, default=180, help="seconds per run (child process)")
    ap.add_argument("--loader-timeout", type=int, default=60, help="DataLoader(timeout=...)")
    ap.add_argument("--out", default=None, help="write the result JSON here")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        json.dump(child(json.loads(args.child)), sys.stdout, sort_keys=True)
        return 0

    results = {}
    for run in RUNS:
        cfg = dict(run, root=os.path.abspath(args.root), loader_timeout=args.loader_timeout)
        t0 = time.perf_counter()
        try:
            p = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", json.dumps(cfg)],
                               capture_output=True, text=True, timeout=args.timeout)
            r = {"rc": p.returncode}
            if p.returncode == 0:
                r.update(json.loads(p.stdout))
            else:
                r["stderr_tail"] = p.stderr[-2000:]
        except subprocess.TimeoutExpired:
            r = {"rc": None, "hang": f"no result after {args.timeout} s (killed)"}
        r["wall_s"] = round(time.perf_counter() - t0, 2)
        results[run["name"]] = r
        status = "ok" if r.get("rc") == 0 else ("HANG" if "hang" in r else f"FAILED rc={r['rc']}")
        print(f"{run['name']:26s} {status:10s} {r['wall_s']:6.1f} s", flush=True)

    ref = results["W0"]
    checks = {}
    ok = True
    for name, r in results.items():
        c: dict = {}
        if r.get("rc") != 0:
            c["ran"] = False
            ok = False
            checks[name] = c
            continue
        n = r["len"]
        per_epoch = []
        for e, ep in enumerate(r["epochs"]):
            seen = [s for b in ep["batches"] for s in b["samples"]]
            idx = sorted(s[1] for s in seen)
            per_epoch.append({
                "batches": len(ep["batches"]),
                "each_sample_once": idx == list(range(n)),
                "epoch_tags_right": all(s[0] == e for s in seen),
                "skipped": sum(b["skipped"] for b in ep["batches"]),
                "same_as_W0": ref.get("rc") == 0 and ep["batches"] == ref["epochs"][e]["batches"],
                "seconds": ep["seconds"],
            })
        c["epochs"] = per_epoch
        c["epochs_differ"] = r["epochs"][0]["batches"] != r["epochs"][1]["batches"]
        if "prefetched" in r:
            c["prefetched_before_fork"] = r["prefetched"]
        good = all(p["each_sample_once"] and p["epoch_tags_right"] and p["same_as_W0"]
                   and not p["skipped"] for p in per_epoch) and c["epochs_differ"]
        c["ok"] = good
        ok &= good
        checks[name] = c

    print()
    print("| run | ran | batches/epoch | each sample once (e0, e1) | identical to W0 (e0, e1) "
          "| epochs differ | wall s |")
    print("|---|---|---|---|---|---|---|")
    for name, c in checks.items():
        r = results[name]
        if not c.get("epochs"):
            why = r.get("hang") or (r.get("stderr_tail", "").strip().splitlines() or ["?"])[-1]
            print(f"| {name} | NO: {why} | | | | | {r['wall_s']} |")
            continue
        ep = c["epochs"]
        print(f"| {name} | yes | {ep[0]['batches']}, {ep[1]['batches']} | "
              f"{ep[0]['each_sample_once']}, {ep[1]['each_sample_once']} | "
              f"{ep[0]['same_as_W0']}, {ep[1]['same_as_W0']} | {c['epochs_differ']} | "
              f"{r['wall_s']} |")
    first = ref["epochs"][0]["batches"][0] if ref.get("rc") == 0 else None
    if first:
        print(f"\nW0 epoch 0 batch 0: samples {first['samples']}, arrays {first['shapes']}")
        for e, ep in enumerate(ref["epochs"]):
            ops: dict = {}
            for b in ep["batches"]:
                for o in b["applied"]:
                    ops[o] = ops.get(o, 0) + 1
            print(f"W0 epoch {e}: ops applied over {ref['len']} samples: {ops}")
    print("\nALL OK" if ok else "\nSOME CHECKS FAILED")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"runs": results, "checks": checks, "pipeline": PIPELINE,
                       "crop": [64, 96]}, f, indent=1, sort_keys=True)
            f.write("\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

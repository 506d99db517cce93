#!/usr/bin/env python3
"""Baseline for `cargo bench --bench shards`: the same job in Python, one thread: read the PNG
pair (bytes), decode both PFMs (numpy reader), the STTR occlusion rule in numpy, and
`webdataset.ShardWriter` writing left/right PNG bytes, disp/occ .npy and json per sample.
Written for this project; needs numpy and webdataset.

    python3 tools/bench/shards_python_baseline.py DATA_ROOT OUT_DIR
"""
import json
import pathlib
import sys
import time

import numpy as np
import webdataset as wds

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from occgen_numpy_baseline import occlusion, read_pfm  # noqa: E402


def main():
    root, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    lefts = sorted(root.glob("**/frames_cleanpass/**/left/*.png"))
    t = time.perf_counter()
    with wds.ShardWriter(str(out / "shard-%06d.tar"), maxcount=10, verbose=0) as sink:
        for lp in lefts:
            rp = pathlib.Path(str(lp).replace("/left/", "/right/"))
            dlp = pathlib.Path(str(lp).replace("frames_cleanpass", "disparity")).with_suffix(".pfm")
            drp = pathlib.Path(str(dlp).replace("/left/", "/right/"))
            dl, dr = read_pfm(dlp), read_pfm(drp)
            ol, orr = occlusion(dl.astype(np.float32), dr.astype(np.float32))
            key = str(lp.relative_to(root).with_suffix("")).replace(".", "_")
            sink.write({"__key__": key, "left.png": lp.read_bytes(), "right.png": rp.read_bytes(),
                        "disp.npy": dl.astype(np.float32), "disp_right.npy": dr.astype(np.float32),
                        "occ.npy": ol, "occ_right.npy": orr, "json": json.dumps({"key": key}).encode()})
    secs = time.perf_counter() - t
    size = sum(p.stat().st_size for p in out.glob("*.tar"))
    print(f"python baseline: {len(lefts)} samples, {len(lefts) / secs:.1f} samples/s, "
          f"{size / 1e6 / secs:.0f} MB/s of shards ({size / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()

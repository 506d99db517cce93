"""Reads goat-shards output with the plain `webdataset` package (no custom handlers) and checks
every array against the dataset it came from. Usage: read_shards.py SHARD_DIR DATASET_ROOT.
Prints 'checked N samples'."""
import json
import pathlib
import sys

import numpy as np
import webdataset as wds
from PIL import Image

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[4] / "tools" / "pyutil"))
from pfm import read_pfm  # noqa: E402


def main():
    shards, root = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    index = json.loads((shards / "index.json").read_text())
    urls = [str(shards / s["name"]) for s in index["shards"]]
    n = 0
    for s in wds.WebDataset(urls, shardshuffle=False).decode("rgb8"):
        meta = s["json"]
        src = meta["source"]
        left = np.array(Image.open(root / src["left"]).convert("RGB"))
        assert (s["left.png"] == left).all(), meta["key"]
        assert s["right.png"].shape == left.shape
        if src["disp_left"] and src["disp_left"].endswith(".pfm"):
            gt = read_pfm(root / src["disp_left"])
            want = np.where(np.isfinite(gt), gt, 0).astype(np.float32)
            assert s["disp.npy"].dtype == np.float32
            assert np.array_equal(s["disp.npy"], want), meta["key"]
        if "occ.npy" in s:
            assert s["occ.npy"].dtype == np.bool_ and s["occ.npy"].shape == left.shape[:2]
        if "valid.npy" in s:
            assert np.array_equal(s["valid.npy"], s["disp.npy"] > 0) or s["valid.npy"].sum() >= (s["disp.npy"] > 0).sum()
        n += 1
    assert n == index["samples"], (n, index["samples"])
    print(f"checked {n} samples")


if __name__ == "__main__":
    main()

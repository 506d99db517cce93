"""The plain PFM reader that the test readers (crates/goat-cli/tests/python) and some reference and benchmark
scripts (tools/reference, tools/bench) share, so the one rule is written once: a one-channel
`Pf` file, header lines then float32 rows stored bottom to top, little-endian when the scale is
negative. Returns `[H, W]` float32, top row first (a flipped view of the file's rows, not a copy).

Scripts import it by path, from wherever they are run:
    sys.path.insert(0, str(<repository>/"tools"/"pyutil")); from pfm import read_pfm
"""
import numpy as np


def read_pfm(path):
    with open(path, "rb") as f:
        f.readline()
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline())
        data = np.fromfile(f, "<f4" if scale < 0 else ">f4").reshape(h, w)
    return np.flipud(data)

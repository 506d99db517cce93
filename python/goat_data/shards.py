"""goat-shards output (WebDataset tar shards plus ``index.json``) as samples for a training loop.

``ShardDataset(directory)`` iterates every sample of the shards ``index.json`` lists, in order,
as GOAT's sample dict (``goat=True``, the default): ``img_left``, ``img_right`` (float32
``[H, W, 3]`` in 0-255, as GOAT's ``read_img``), ``gt_disp`` (float32 ``[H, W]``, 0 where there
is no ground truth, as goat-shards stores it and GOAT's loss masks it), ``occu_left`` (bool,
true = occluded), and where the shard has them ``gt_disp_right``, ``occu_right``, ``valid``;
``key`` and ``meta`` (the sample's JSON, as text) always. With ``goat=False`` the members come back under
their own names (``left.png`` as uint8, ``disp.npy``, ...).

When PyTorch is installed, ``ShardDataset`` is a ``torch.utils.data.IterableDataset``: each
DataLoader worker of each rank (``torch.distributed`` when initialised, else the ``RANK`` and
``WORLD_SIZE`` environment variables) reads its own shards, shard ``i`` going to reader
``i % (world_size * num_workers)``, so every sample is read once per epoch. PyTorch is optional.
"""

import io as _io
import json as _json
import os as _os
import re as _re
import tarfile as _tarfile

import numpy as _np

from . import _native

__all__ = ["ShardDataset", "ShardSamples", "iter_shard", "goat_sample"]

# WebDataset's rule: the key is the member's path up to the first dot of its file name.
_KEY = _re.compile(r"^((?:.*/|)[^.]+)[.]([^/]*)$")


def _decode(name, data):
    if name.endswith(".png") or name.endswith(".jpg"):
        return _native.decode_image(data)
    if name.endswith(".npy"):
        return _np.load(_io.BytesIO(data), allow_pickle=False)
    if name == "json" or name.endswith(".json"):
        return _json.loads(data)
    return data


def iter_shard(path):
    """The samples of one tar shard, in order, each a dict of member name to decoded value
    (images ``uint8 [H, W, 3]``, ``.npy`` arrays, ``json`` parsed) plus ``__key__``."""
    current, sample = None, {}
    with _tarfile.open(path, "r:*") as tar:
        for member in tar:
            if not member.isfile():
                continue
            m = _KEY.match(member.name)
            if not m:
                continue
            key, ext = m.group(1), m.group(2)
            if key != current:
                if sample:
                    yield sample
                current, sample = key, {"__key__": key}
            sample[ext] = _decode(ext, tar.extractfile(member).read())
    if sample:
        yield sample


def goat_sample(s):
    """A goat-shards sample (from :func:`iter_shard`) as GOAT's loaders give one."""
    out = {
        "img_left": s["left.png"].astype(_np.float32),
        "img_right": s["right.png"].astype(_np.float32),
        "key": s.get("json", {}).get("key", s["__key__"]),
        # JSON text: the default collate of a DataLoader batches strings, not nested None.
        "meta": _json.dumps(s.get("json", {}), sort_keys=True),
    }
    for member, name in [
        ("disp.npy", "gt_disp"),
        ("disp_right.npy", "gt_disp_right"),
        ("occ.npy", "occu_left"),
        ("occ_right.npy", "occu_right"),
        ("valid.npy", "valid"),
    ]:
        if member in s:
            out[name] = s[member]
    return out


def _reader_of():
    """(this reader's index, number of readers) over DataLoader workers and ranks."""
    rank, world = 0, 1
    worker, workers = 0, 1
    try:
        import torch.distributed as dist
        import torch.utils.data as tud

        if dist.is_available() and dist.is_initialized():
            rank, world = dist.get_rank(), dist.get_world_size()
        else:
            rank = int(_os.environ.get("RANK", 0))
            world = int(_os.environ.get("WORLD_SIZE", 1))
        info = tud.get_worker_info()
        if info is not None:
            worker, workers = info.id, info.num_workers
    except ImportError:
        rank = int(_os.environ.get("RANK", 0))
        world = int(_os.environ.get("WORLD_SIZE", 1))
    return rank * workers + worker, world * workers


try:
    from torch.utils.data import IterableDataset as _Base
except ImportError:  # PyTorch is optional.
    _Base = object


class ShardDataset(_Base):
    """Every sample of a goat-shards directory (see the module's documentation)."""

    def __init__(self, directory, goat=True, transform=None):
        self.directory = _os.fspath(directory)
        index_path = _os.path.join(self.directory, "index.json")
        with open(index_path) as f:
            self.index = _json.load(f)
        names = [s["name"] for s in self.index["shards"]]
        for n in names:
            # index.json is input: only plain file names inside the directory are read.
            if _os.path.basename(n) != n or n in ("", ".", ".."):
                raise ValueError(f"{index_path}: shard name {n!r} is not a plain file name")
        self.shards = [_os.path.join(self.directory, n) for n in names]
        self.goat = goat
        self.transform = transform

    def __len__(self):
        return int(self.index["samples"])

    def __iter__(self):
        me, readers = _reader_of()
        for i, path in enumerate(self.shards):
            if i % readers != me:
                continue
            for s in iter_shard(path):
                s = goat_sample(s) if self.goat else s
                yield self.transform(s) if self.transform else s


class ShardSamples:
    """Random access to a goat-shards directory: ``samples[i]`` seeks to sample ``i`` through
    the sample records goat-shards writes beside each shard (``{shard}.samples.json``: every
    member's offset and length, a per-sample hash) and reads only its bytes; ``verify=True``
    checks each sample's hash. A map-style dataset (``torch.utils.data.Dataset`` protocol:
    ``__len__`` and ``__getitem__``), for shuffled sampling and mid-epoch resume. Shards written
    as ``.tar.gz`` have no offsets and are refused."""

    def __init__(self, directory, goat=True, verify=False, transform=None):
        self.directory = _os.fspath(directory)
        with open(_os.path.join(self.directory, "index.json")) as f:
            self.index = _json.load(f)
        self.algorithm = self.index.get("hash_algorithm", "sha256")
        self.goat, self.verify, self.transform = goat, verify, transform
        self._where = []  # (shard path, record)
        for s in self.index["shards"]:
            listing = s.get("samples_file")
            if not listing or _os.path.basename(listing) != listing:
                raise ValueError(
                    f"{self.directory}: shard {s['name']!r} has no sample records "
                    "(written before goat-shards recorded them: rewrite the shards)"
                )
            with open(_os.path.join(self.directory, listing)) as f:
                records = _json.load(f)["samples"]
            path = _os.path.join(self.directory, _os.path.basename(s["name"]))
            for r in records:
                if r["offset"] is None:
                    raise ValueError(f"{path}: a .tar.gz shard cannot be read from an offset")
                self._where.append((path, r))

    def __len__(self):
        return len(self._where)

    def __getitem__(self, i):
        path, r = self._where[i]
        named = []
        with open(path, "rb") as f:
            for field, offset, size in r["members"]:
                f.seek(offset)
                named.append((field, f.read(size)))
        # The hash first: a damaged member is reported as such, not as a decoding error.
        if self.verify:
            h = _native.sample_hash(self.algorithm, [(f"{r['key']}.{k}", d) for k, d in named])
            if h != r["hash"]:
                raise ValueError(f"{path}: sample {r['key']}: hash {h} does not match {r['hash']}")
        sample = {"__key__": r["key"]}
        for field, data in named:
            sample[field] = _decode(field, data)
        s = goat_sample(sample) if self.goat else sample
        return self.transform(s) if self.transform else s

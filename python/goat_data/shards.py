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
import stat as _stat
import tarfile as _tarfile
import warnings as _warnings

import numpy as _np

from . import _native

__all__ = ["ShardDataset", "ShardSamples", "iter_shard", "goat_sample"]

# WebDataset's rule: the key is the member's path up to the first dot of its file name.
_KEY = _re.compile(r"^((?:.*/|)[^.]+)[.]([^/]*)$")

# The shard layout, from its one table (goat_data::shard::layout in the Rust library): member
# names, what they hold, their keys in GOAT's sample dict, and the index's file name.
_LAYOUT = _json.loads(_native.shard_layout())
_INDEX = _LAYOUT["index"]
# Every sample has its images (GOAT's float32 ``img_left``, ``img_right``) and its metadata.
_IMAGES = [(m["name"], m["goat_key"]) for m in _LAYOUT["members"] if m["kind"] == "image"]
_META = next(m["name"] for m in _LAYOUT["members"] if m["kind"] == "json")
# The others where the sample has them, in GOAT's order (disparities, occlusion masks, validity).
_OPTIONAL = [
    (m["name"], m["goat_key"])
    for m in sorted(_LAYOUT["members"], key=lambda m: _LAYOUT["kinds"].index(m["kind"]))
    if not m["required"]
]


def _decode(name, data):
    if name.endswith(".png") or name.endswith(".jpg"):
        return _native.decode_image(data)
    if name.endswith(".npy"):
        return _np.load(_io.BytesIO(data), allow_pickle=False)
    if name == _META or name.endswith(".json"):
        return _json.loads(data)
    return data


def _regular(path, limit=None):
    """``path``'s size, after checking it is a regular file (never a FIFO or a device, which
    would hang or never end) of at most ``limit`` bytes."""
    st = _os.stat(path)
    if not _stat.S_ISREG(st.st_mode):
        raise ValueError(f"{path}: not a regular file")
    if limit is not None and st.st_size > limit:
        raise ValueError(f"{path}: {st.st_size} bytes, more than the {limit} a listing may have")
    return st.st_size


def _read_json(path, limit=1 << 28):
    _regular(path, limit)
    with open(path, "rb") as f:
        try:
            return _json.loads(f.read())
        except ValueError as e:
            raise ValueError(f"{path}: not JSON: {e}") from None


def _plain_name(directory, name, what):
    """``directory/name`` for a plain file name from a listing (never a path leading out)."""
    if not isinstance(name, str) or _os.path.basename(name) != name or name in ("", ".", ".."):
        raise ValueError(f"{directory}: {what} {name!r} is not a plain file name")
    return _os.path.join(directory, name)


def iter_shard(path):
    """The samples of one tar shard, in order, each a dict of member name to decoded value
    (images ``uint8 [H, W, 3]``, ``.npy`` arrays, ``json`` parsed) plus ``__key__``."""
    _regular(path)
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
    out = {name: s[member].astype(_np.float32) for member, name in _IMAGES}
    out["key"] = s.get(_META, {}).get("key", s["__key__"])
    # JSON text: the default collate of a DataLoader batches strings, not nested None.
    out["meta"] = _json.dumps(s.get(_META, {}), sort_keys=True)
    for member, name in _OPTIONAL:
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
        self.index = _read_json(_os.path.join(self.directory, _INDEX))
        # index.json is input: only plain file names inside the directory are read.
        self.shards = [_plain_name(self.directory, s["name"], "shard") for s in self.index["shards"]]
        self.goat = goat
        self.transform = transform

    def __len__(self):
        return int(self.index["samples"])

    def __iter__(self):
        me, readers = _reader_of()
        if len(self.shards) < readers:
            # Whole shards are dealt out: some readers get none (under DDP, a rank without
            # samples leaves the others waiting in their collectives).
            _warnings.warn(
                f"{self.directory}: {len(self.shards)} shards for {readers} readers (ranks x "
                "workers): some read nothing; write more, smaller shards (--max-samples)"
            )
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
        self.index = _read_json(_os.path.join(self.directory, _INDEX))
        self.algorithm = self.index.get("hash_algorithm", "sha256")
        self.goat, self.verify, self.transform = goat, verify, transform
        self._where = []  # (shard path, record)
        for s in self.index["shards"]:
            path = _plain_name(self.directory, s["name"], "shard")
            listing = s.get("samples_file")
            if listing is None:
                raise ValueError(
                    f"{path}: no sample records (written before goat-shards recorded them: "
                    "rewrite the shards)"
                )
            lpath = _plain_name(self.directory, listing, "sample records")
            data = _read_json(lpath)
            if data.get("hash_algorithm") != self.algorithm:
                raise ValueError(
                    f"{lpath}: hash algorithm {data.get('hash_algorithm')!r} is not the "
                    f"index's {self.algorithm!r}"
                )
            records = data.get("samples")
            size = _regular(path)
            if not isinstance(records, list) or len(records) != s["samples"]:
                n = len(records) if isinstance(records, list) else records
                raise ValueError(f"{lpath}: {n} sample records, index.json says {s['samples']}")
            for i, r in enumerate(records):
                self._where.append((path, _checked_record(lpath, i, r, size)))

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
        for (field, data), (_, _, size) in zip(named, r["members"]):
            if len(data) != size:
                raise ValueError(f"{path}: sample {r['key']}: {field} is cut short")
        if self.verify:
            h = _native.sample_hash(self.algorithm, [(f"{r['key']}.{k}", d) for k, d in named])
            if h != r["hash"]:
                raise ValueError(f"{path}: sample {r['key']}: hash {h} does not match {r['hash']}")
        sample = {"__key__": r["key"]}
        for field, data in named:
            sample[field] = _decode(field, data)
        s = goat_sample(sample) if self.goat else sample
        return self.transform(s) if self.transform else s


def _checked_record(lpath, i, r, shard_size):
    """Sample record ``i`` of ``lpath``, after checking its shape and that every member lies
    inside the record's own bytes, inside the shard."""

    def bad(what):
        return ValueError(f"{lpath}: sample record {i}: {what}")

    if not isinstance(r, dict) or not isinstance(r.get("key"), str):
        raise bad("not a record with a key")
    off, size = r.get("offset"), r.get("size")
    if off is None:
        raise bad("no offset (a .tar.gz shard cannot be read from an offset)")
    ints = (off, size)
    if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in ints):
        raise bad(f"offset {off!r} and size {size!r} must be integers >= 0")
    if off + size > shard_size:
        raise bad(f"bytes {off}..{off + size} lie beyond the shard's {shard_size}")
    members = r.get("members")
    if not isinstance(members, list) or not members:
        raise bad("no members")
    for m in members:
        if not (isinstance(m, list) and len(m) == 3):
            raise bad(f"member {m!r} is not [field, offset, length]")
        field, mo, n = m
        if not isinstance(field, str) or "/" in field or field.startswith("."):
            raise bad(f"field {field!r}")
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in (mo, n)):
            raise bad(f"member {field}: offset {mo!r}, length {n!r}")
        if mo < off or mo + n > off + size:
            raise bad(f"member {field} ({mo}..{mo + n}) lies outside its sample ({off}..{off + size})")
    return r

"""Training straight from dataset trees: :class:`StereoDataset` (map-style, for PyTorch's
``DataLoader`` or plain numpy), :class:`StereoSampler` (an epoch order that is a pure function
of the seed and the epoch, dealt to DDP ranks, resumable mid-epoch at another world size),
:func:`collate`, :func:`scan` and :func:`read_sample`.

A sample is a dict with GOAT's keys: ``img_left``, ``img_right`` (``uint8 [H, W, 3]``),
``gt_disp`` (``float32 [H, W]``, 0 where there is no ground truth, or NaN with
``invalid="nan"``), ``occu_left`` (``bool``, true = occluded), and where the dataset has them
``valid`` (``bool``: the pixels with ground truth), ``disp_right``, ``valid_right``,
``occu_right``, and for pseudo masks with a confidence ``lr_error_left``/``lr_error_right``
(``float32``: the left-right disagreement in pixels, NaN where undefined); and ``meta``: ``key``, ``dataset``, ``split``, ``index``, ``epoch``, ``root``,
``files`` (the source files under the manifest record's names ``left``, ``right``,
``disp_left``, ...), ``occlusion`` (where the masks came from: ``files``, ``sttr``,
``middlebury``, ``left-only``, ``none``) and ``augmentation`` (what each op drew).

Reading a sample (both images, the disparities, their validity, the occlusion masks and the
augmentation) is one call into the Rust library with the GIL released, the same code the
``goat-*`` tools run; the sample records stay in Rust. See ``docs/python.md``.
"""

import json as _json
import math as _math
import numbers as _numbers
import os as _os
import pathlib as _pathlib
import warnings as _warnings

import numpy as _np

from . import _native
from ._native import GoatError

__all__ = ["StereoDataset", "StereoSampler", "collate", "scan", "read_sample", "Skipped"]

_OCCLUSION = ("auto", "files", "sttr", "middlebury", "left-only", "none")
_STATE_VERSION = 1


def _int(name, v, lo=0, hi=2**64 - 1):
    """``v`` as an int in ``lo..=hi``: integral numbers only (not bool, not 1.5)."""
    if isinstance(v, bool) or not isinstance(v, _numbers.Integral):
        raise GoatError(f"{name}={v!r}: an integer is needed")
    v = int(v)
    if not lo <= v <= hi:
        raise GoatError(f"{name}={v}: must be in {lo}..{hi}")
    return v


def _warn_outside(left_out):
    # The library's words, one per file the scan left out (outside the root, not UTF-8, a FIFO).
    for message in left_out:
        _warnings.warn(message, stacklevel=3)


def scan(root, family="auto", split=None, manifest=None):
    """The samples of the dataset tree ``root`` as ``goat-manifest scan`` lists them: one dict
    per sample with the manifest's keys and fields (``key``, ``dataset``, ``split``, ``left``,
    ``right``, ``disp_left``, ...; paths relative to ``root``), sorted by key. ``family``
    (``"kitti"``, ``"sceneflow"``, ``"synthetic"``, ...; ``"auto"``: all) and ``split`` keep
    only those; ``manifest`` reads a manifest file instead of scanning. Files that resolve
    outside ``root`` (symbolic links out of the tree) are never read and are named in a
    warning."""
    text, outside = _native.scan(
        str(root), None if manifest is None else str(manifest), split, family
    )
    _warn_outside(outside)
    return [_json.loads(line) for line in text.splitlines() if line]


def _options(occlusion, convention, augment, crop, seed, threads, allow_outside_root):
    if occlusion is None:
        occlusion = "none"
    if occlusion not in _OCCLUSION:
        raise GoatError(f"occlusion={occlusion!r}: choose one of {', '.join(_OCCLUSION)} or None")
    pipeline = None
    if augment is not None:
        # An Augment (GOAT's chain when made without a pipeline), "goat", a pipeline dict, or
        # goat-augment's JSON text.
        if hasattr(augment, "pipeline_json"):
            pipeline = augment.pipeline_json or "goat"
        else:
            pipeline = augment if isinstance(augment, str) else _json.dumps(augment)
    if crop is not None:
        crop = [_int("crop height", crop[0], 1, 2**32 - 1), _int("crop width", crop[1], 1, 2**32 - 1)]
    return {
        "occlusion": occlusion,
        "convention": convention,
        "pipeline": pipeline,
        "crop": crop,
        "seed": _int("seed", seed),
        "threads": _int("threads", threads, 1, 1024),
        "allow_outside_root": bool(allow_outside_root),
    }


class _Records:
    """Manifest records given directly as a source (what :func:`read_sample` reads)."""

    def __init__(self, records, root):
        self.records, self.root = records, root


def _source(src, root, weight):
    """``{"root", "manifest", "weight"}`` of a source: a directory (scanned) or a manifest
    file (its paths relative to ``root``, default: the manifest's directory)."""
    if isinstance(weight, bool) or not isinstance(weight, _numbers.Real) or not (
            _math.isfinite(weight) and weight > 0):
        raise GoatError(f"{src}: mixture weight {weight!r} must be a finite number > 0")
    if isinstance(src, _Records):
        return {"root": str(src.root), "manifest": None, "weight": float(weight),
                "entries": src.records}
    p = _pathlib.Path(_os.fspath(src))
    if p.is_dir():
        return {"root": str(p), "manifest": None, "weight": float(weight)}
    if p.is_file():
        r = p.parent if root is None else _pathlib.Path(_os.fspath(root))
        return {"root": str(r), "manifest": str(p), "weight": float(weight)}
    raise FileNotFoundError(f"{p}: neither a dataset directory nor a manifest file")


class Skipped:
    """What :meth:`StereoDataset.__getitems__` puts in place of a sample it could not read when
    ``on_error="skip"``: its index, key and the error's message. :func:`collate` drops it
    and lists it under ``batch["skipped"]``."""

    __slots__ = ("index", "key", "error")

    def __init__(self, index, key, error):
        self.index, self.key, self.error = index, key, error

    def __repr__(self):
        return f"Skipped(index={self.index}, key={self.key!r}, error={self.error!r})"

    def __reduce__(self):
        return (Skipped, (self.index, self.key, self.error))


class StereoDataset:
    """A map-style dataset over a dataset root, a manifest, or a weighted mixture of them.

    ``source``: a dataset directory (scanned for every layout goat-data knows), a manifest file
    (paths relative to ``root``, default its directory), or a list of ``(source, weight)``
    pairs: the mixture ``goat-shards write --mix`` makes (the same picks and keys, ``length``
    samples, default all entries of all sources). ``split`` and ``family`` keep only those
    samples.

    ``occlusion``: ``"auto"`` (the masks the dataset ships or names; else the left-right check
    of both views' disparities by ``convention``, bit for bit ``goat-occgen goat``'s masks; else
    the left-only rule on dense left ground truth; else none, as for KITTI's LiDAR ground
    truth unless ``goat-occgen goat`` put pseudo masks in place), a rule forced by name (``"files"``, ``"sttr"``, ``"middlebury"``, ``"left-only"``),
    or ``None``. ``crop`` ``(height, width)``: a random crop, the last op after ``augment`` (an
    :class:`goat_data.Augment`, ``"goat"`` for GOAT's chain, a pipeline dict or goat-augment's
    JSON; an ``Augment``'s own seed is not used: the dataset's ``seed`` is). Without
    ``augment``, only the crop's window is decoded: the same arrays as the whole frame
    cropped (``docs/python.md``). The randomness of a
    sample is keyed on ``(seed, epoch, key)``, never on the worker that reads it.

    ``invalid``: ``"zero"`` (GOAT's convention) or ``"nan"`` for pixels without ground truth.
    ``threads``: Rust threads per process for :meth:`__getitems__` (1: a DataLoader worker
    uses one). ``on_error``: ``"raise"`` (a :class:`GoatError` or ``OSError`` naming the file
    and the value) or ``"skip"`` (the sample becomes a :class:`Skipped`, counted in
    :attr:`errors` of the process that read it, which :func:`collate` drops from its batch and
    lists). A manifest's paths outside its root are refused unless ``allow_outside_root``; a
    scan never follows a symbolic link out of its root (files and directories so linked are
    named in a warning and left out; make a manifest of them to read them). Sample keys must
    be unique (their randomness is drawn by key). A convention forced by name
    (``occlusion="sttr"``) gives no masks where a sample has one view's disparity only.
    """

    def __init__(
        self,
        source,
        *,
        root=None,
        split=None,
        family=None,
        length=None,
        occlusion="auto",
        convention="sttr",
        augment=None,
        crop=None,
        seed=0,
        invalid="zero",
        threads=1,
        on_error="raise",
        allow_outside_root=False,
    ):
        if on_error not in ("raise", "skip"):
            raise GoatError(f"on_error={on_error!r}: choose 'raise' or 'skip'")
        if invalid not in ("zero", "nan"):
            raise GoatError(f"invalid={invalid!r}: choose 'zero' or 'nan'")
        if isinstance(source, (list, tuple)):
            if not source:
                raise GoatError("an empty mixture")
            sources = [_source(s, root, w) for s, w in source]
        else:
            sources = [_source(source, root, 1.0)]
        opts = _options(occlusion, convention, augment, crop, seed, threads, allow_outside_root)
        self._native, outside = _native.Dataset(
            _json.dumps(sources), _json.dumps(opts), length, split, family
        )
        _warn_outside(outside)
        self.invalid = invalid
        self.on_error = on_error
        self.epoch = 0
        #: ``(index, key, message)`` of each sample skipped in this process.
        self.errors = []

    def __len__(self):
        return len(self._native)

    def set_epoch(self, epoch):
        """The epoch whose randomness plain indices get (a :class:`StereoSampler` passes
        ``(epoch, index)`` pairs instead, which persistent workers need)."""
        self.epoch = _int("epoch", epoch)

    def _item(self, idx):
        if isinstance(idx, tuple):
            epoch, i = idx
        else:
            epoch, i = self.epoch, idx
        epoch = _int("epoch", epoch)
        if isinstance(i, bool) or not isinstance(i, _numbers.Integral):
            raise TypeError(f"sample index {i!r}: an integer is needed")
        i = int(i)
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"index {idx} out of range for {n} samples")
        return int(epoch), i

    def __getitem__(self, idx):
        """Sample ``idx`` (an index, or an ``(epoch, index)`` pair from :class:`StereoSampler`)."""
        epoch, i = self._item(idx)
        try:
            return self._native.get(i, epoch, self.invalid)
        except (GoatError, OSError) as e:
            if self.on_error == "raise":
                raise
            return self._skip(i, e)

    def __getitems__(self, indices):
        """The samples of ``indices``, decoded in parallel on :attr:`threads` Rust threads
        (PyTorch's batched fetch)."""
        items = [self._item(idx) for idx in indices]
        out = self._native.get_many(items, self.invalid)
        for k, s in enumerate(out):
            if isinstance(s, BaseException):
                if self.on_error == "raise":
                    raise s
                out[k] = self._skip(items[k][1], s)
        return out

    def _skip(self, i, e):
        key = self.record(i)["key"]
        self.errors.append((i, key, str(e)))
        _warnings.warn(f"skipped sample {i} ({key}): {e}", stacklevel=3)
        return Skipped(i, key, str(e))

    def record(self, i):
        """Sample ``i``'s manifest record (a dict, paths relative to its root) with ``root``."""
        _, i = self._item((0, i))
        text, root = self._native.record(i)
        r = _json.loads(text)
        r["root"] = str(root)
        return r

    def keys(self):
        """Every sample's key, in order."""
        return self._native.keys()

    def fingerprint(self):
        """A hash of the samples' keys in order."""
        return self._native.fingerprint()

    def __getstate__(self):
        return {
            "native": self._native.state(),
            "invalid": self.invalid,
            "on_error": self.on_error,
            "epoch": self.epoch,
        }

    def __setstate__(self, state):
        self._native = _native.Dataset.from_state(state["native"])
        self.invalid = state["invalid"]
        self.on_error = state["on_error"]
        self.epoch = state["epoch"]
        self.errors = []


def read_sample(record, root=None, **options):
    """Reads one sample from its manifest record (a dict from :func:`scan`, or
    :meth:`StereoDataset.record`); ``root`` defaults to the record's ``root``. ``options``:
    those of :class:`StereoDataset` (``occlusion``, ``crop``, ``augment``, ``seed``, ...;
    ``epoch`` too)."""
    record = dict(record)
    root = record.pop("root", None) if root is None else root
    record.pop("root", None)
    if root is None:
        raise GoatError("read_sample needs the record's root")
    epoch = options.pop("epoch", 0)
    ds = StereoDataset(_Records([record], _os.fspath(root)), **options)
    return ds[(epoch, 0)]


def _distributed():
    """(rank, world size) of ``torch.distributed`` when it is initialised, else (0, 1)."""
    try:
        import torch.distributed as dist
    except ImportError:
        return 0, 1
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


class StereoSampler:
    """The order of an epoch over a :class:`StereoDataset` (or ``n`` samples), dealt to ranks,
    resumable mid-epoch.

    The order of epoch ``e`` is a permutation that depends only on ``(seed, e)`` and the
    number of samples (``shuffle=False``: ``0..n``). Rank ``r`` of ``world_size`` (default
    ``torch.distributed``'s, when initialised) takes every ``world_size``-th sample of it; the
    end is padded with the first samples of what is left so that every rank gets as many
    (:attr:`padding` lists them), unless ``drop_last``. It yields ``(epoch, index)`` pairs,
    which :class:`StereoDataset` reads with that epoch's randomness (also in persistent
    workers, which never see :meth:`set_epoch`).

    Resuming: call :meth:`advance` with the number of samples the training loop has consumed
    (not those the DataLoader's workers prefetched), then :meth:`state_dict`; a sampler given
    that state with :meth:`load_state_dict` (at any world size) yields exactly the rest of
    the epoch, every sample once over all ranks (plus padding: the rest's first samples
    again). One rank's state assumes every rank consumed as many samples (DDP's lock step).
    Where ranks may stand at different steps, give :meth:`load_state_dict` the list of every
    rank's state: it resumes with exactly the samples none of them consumed.
    """

    def __init__(self, data, *, seed=0, shuffle=True, rank=None, world_size=None,
                 drop_last=False):
        if isinstance(data, StereoDataset):
            self.length, self._fingerprint = len(data), data.fingerprint()
        else:
            self.length, self._fingerprint = _int("the number of samples", data, 0, 2**63 - 1), None
        if rank is None and world_size is None:
            rank, world_size = _distributed()
        elif rank is None or world_size is None:
            raise GoatError("give both rank and world_size, or neither")
        world_size = _int("world_size", world_size, 1, _native.MAX_WORLD_SIZE)
        rank = _int("rank", rank, 0, world_size - 1)
        self.seed, self.shuffle, self.drop_last = _int("seed", seed), bool(shuffle), bool(drop_last)
        self.rank, self.world_size = rank, world_size
        self.epoch = 0
        self._start = 0  # position in the epoch's order where this epoch's iteration starts
        self._extra = ()  # positions beyond _start consumed before this iteration (sorted)
        self._consumed = 0  # samples this rank consumed since then
        self._resumed = False  # a loaded state's position not yet iterated
        self.padding = []

    def set_epoch(self, epoch):
        """Starts epoch ``epoch`` from its beginning, except the epoch a loaded state stopped
        in, before it is iterated: that one goes on where the state says (so the usual
        ``for epoch in range(start, n): sampler.set_epoch(epoch)`` resumes)."""
        epoch = _int("epoch", epoch)
        if self._resumed and epoch == self.epoch:
            return
        self.epoch, self._start, self._extra = epoch, 0, ()
        self._consumed, self._resumed = 0, False

    def _share(self):
        return _native.epoch_share(self.length, self.seed, self.epoch, self.shuffle,
                                   self._start, self.rank, self.world_size, self.drop_last,
                                   list(self._extra))

    def __iter__(self):
        indices, self.padding = self._share()
        self._resumed = False
        epoch = self.epoch
        return ((epoch, i) for i in indices)

    def __len__(self):
        return self._share_len()

    def advance(self, n):
        """Records that the training loop consumed ``n`` more samples on this rank."""
        self._consumed += _int("advance", n, 0, self.length)

    def _consumed_by(self, ranks):
        """The position reached, as (prefix length, sorted positions beyond it), if rank ``r``
        consumed ``ranks[r]`` samples of its share (or, ``ranks`` an int, every rank as many):
        the library's ``order::Position::after``."""
        if isinstance(ranks, int):
            ranks = [ranks] * self.world_size
        start, extra = _native.epoch_position(self.length, self._start, list(self._extra),
                                              list(ranks), self.world_size, self.drop_last)
        return start, extra

    def _share_len(self):
        """How many samples each rank's share of this iteration holds."""
        rest = self.length - self._start - len(self._extra)
        return rest // self.world_size if self.drop_last else -(-rest // self.world_size)

    def state_dict(self):
        """The position reached: every rank's consumed samples counted as this rank's (ranks
        advance in step), with the seed, epoch, the dataset's fingerprint, and this rank's own
        count and basis, which :meth:`load_state_dict` uses when given every rank's state."""
        if not self._extra:
            consumed, extra = min(self._start + self._consumed * self.world_size, self.length), []
        else:
            consumed, extra = self._consumed_by(min(self._consumed, self._share_len()))
        return {
            # A position with holes is version 2, so that a reader of version 1 (which knows
            # no `extra`) refuses it rather than reading the holes' samples again.
            "version": _STATE_VERSION + 1 if extra else _STATE_VERSION,
            "seed": self.seed,
            "shuffle": self.shuffle,
            "epoch": self.epoch,
            "length": self.length,
            "consumed": consumed,
            "extra": extra,
            "fingerprint": self._fingerprint,
            "rank": self.rank,
            "world_size": self.world_size,
            "drop_last": self.drop_last,
            # At most the share (a loop may advance by a whole batch past a short last one).
            "rank_consumed": min(self._consumed, self._share_len()),
            "basis": [self._start, list(self._extra)],
        }

    def _check_state(self, state):
        if not isinstance(state, dict):
            raise GoatError(f"a sampler state is a dict, not {type(state).__name__}")
        want = {"version": int, "seed": int, "shuffle": bool, "epoch": int, "length": int,
                "consumed": int}
        for k, t in want.items():
            v = state.get(k)
            if type(v) is not t:
                raise GoatError(f"sampler state: {k}={v!r} is not {t.__name__}")
        if state["version"] not in (_STATE_VERSION, _STATE_VERSION + 1):
            raise GoatError(f"sampler state version {state['version']} (this reads "
                            f"{_STATE_VERSION} and {_STATE_VERSION + 1})")
        if state["length"] != self.length:
            raise GoatError(f"sampler state of {state['length']} samples, this has {self.length}")
        fingerprint = state.get("fingerprint")
        if fingerprint is not None and type(fingerprint) is not str:
            raise GoatError(f"sampler state: fingerprint={fingerprint!r} is not a string")
        if self._fingerprint is not None and fingerprint not in (None, self._fingerprint):
            raise GoatError("sampler state of another dataset (its keys differ)")
        if (state["seed"], state["shuffle"]) != (self.seed, self.shuffle):
            raise GoatError(
                f"sampler state of seed {state['seed']} shuffle {state['shuffle']}, this is "
                f"seed {self.seed} shuffle {self.shuffle}"
            )
        if not 0 <= state["consumed"] <= self.length:
            raise GoatError(f"sampler state: consumed {state['consumed']} of {self.length}")
        if not 0 <= state["epoch"] < 2**64:
            raise GoatError(f"sampler state: epoch {state['epoch']} is not in 0..2^64")
        extra = self._positions("extra", state.get("extra", []), state["consumed"])
        if extra and state["version"] == _STATE_VERSION:
            raise GoatError(f"sampler state of version {_STATE_VERSION} with extra positions "
                            f"(those are version {_STATE_VERSION + 1})")
        return extra

    def _positions(self, what, v, start):
        """``v`` checked as a sorted list of distinct positions in ``start + 1 .. length``."""
        if not isinstance(v, (list, tuple)) or any(type(p) is not int for p in v):
            raise GoatError(f"sampler state: {what}={v!r} is not a list of positions")
        if list(v) != sorted(set(v)) or (v and not start < v[0] <= v[-1] < self.length):
            raise GoatError(
                f"sampler state: {what} must be distinct sorted positions in "
                f"{start + 1}..{self.length - 1}"
            )
        return tuple(v)

    def load_state_dict(self, state):
        """Resumes at ``state`` (from :meth:`state_dict`, at any world size): one rank's state,
        which counts every rank as having consumed as many samples, or the list of every
        rank's states of one step, which resumes with exactly the samples none consumed also
        where the ranks stood at different steps. A state of another dataset, seed or format,
        or a list that is not one state per rank of one run, is refused."""
        if isinstance(state, (list, tuple)):
            return self._load_states(list(state))
        extra = self._check_state(state)
        self.epoch, self._start, self._extra = state["epoch"], state["consumed"], extra
        self._consumed, self._resumed = 0, True

    def _load_states(self, states):
        if not states:
            raise GoatError("sampler states: an empty list (give every rank's state)")
        for st in states:
            self._check_state(st)
            for k, t in (("rank", int), ("world_size", int), ("rank_consumed", int),
                         ("drop_last", bool), ("basis", list)):
                if type(st.get(k)) is not t:
                    raise GoatError(f"sampler state: {k}={st.get(k)!r} is not {t.__name__} "
                                    f"(a state from before per-rank counts cannot be merged)")
            basis = st["basis"]
            if not (len(basis) == 2 and type(basis[0]) is int and 0 <= basis[0] <= self.length
                    and st["consumed"] >= basis[0]):
                raise GoatError(f"sampler state: basis={basis!r} is not [start, positions] "
                                f"at or before consumed {st['consumed']}")
            self._positions("basis", basis[1], basis[0])
        first = states[0]
        world = first["world_size"]
        if world != len(states):
            raise GoatError(f"{len(states)} sampler states of a run of world size {world}: give "
                            f"one for each rank")
        if sorted(st["rank"] for st in states) != list(range(world)):
            got = sorted(st["rank"] for st in states)
            raise GoatError(f"sampler states of ranks {got}: need one for each rank 0..{world - 1}")
        for st in states:
            for k in ("epoch", "world_size", "drop_last", "basis", "fingerprint"):
                if st.get(k) != first.get(k):
                    raise GoatError(f"sampler states disagree on {k} ({first.get(k)!r} against "
                                    f"{st.get(k)!r}): not one step of one run")
        basis = first["basis"]
        # The run's sampler, as it stood: its basis, its world size and dealing.
        run = StereoSampler(self.length, seed=self.seed, shuffle=self.shuffle, rank=0,
                            world_size=world, drop_last=first["drop_last"])
        run.epoch, run._start, run._extra = first["epoch"], basis[0], tuple(basis[1])
        counts = [0] * world
        for st in states:
            if not 0 <= st["rank_consumed"] <= run._share_len():
                raise GoatError(f"sampler state of rank {st['rank']}: rank_consumed "
                                f"{st['rank_consumed']} of a share of {run._share_len()}")
            counts[st["rank"]] = st["rank_consumed"]
        consumed, rest = run._consumed_by(counts)
        self.epoch, self._start, self._extra = first["epoch"], consumed, tuple(rest)
        self._consumed, self._resumed = 0, True


def collate(batch):
    """Stacks a batch of samples: arrays of the same key into one array (a ``torch.Tensor``
    when PyTorch is installed); a key some samples lack (occlusion in a mixture of KITTI and
    SceneFlow) is filled there with zeros (disparities: the samples' "no ground truth" value,
    0 or NaN), with ``has_<key>`` (bool per sample) beside it; ``meta`` becomes a list;
    :class:`Skipped` samples are dropped and listed in ``skipped``. A batch whose samples were
    all skipped has only ``meta`` (empty) and ``skipped``. PyTorch's default collate cannot
    take a :class:`Skipped`: use this one with ``on_error="skip"``."""
    skipped = [s for s in batch if isinstance(s, Skipped)]
    samples = [s for s in batch if not isinstance(s, Skipped)]
    try:
        import torch
    except ImportError:
        torch = None
    out = {}
    keys = []
    for s in samples:
        keys.extend(k for k in s if k != "meta" and k not in keys)
    for k in keys:
        have = [k in s for s in samples]
        arrays = [s.get(k) for s in samples]
        ref = next(a for a in arrays if a is not None)
        shapes = {a.shape for a in arrays if a is not None}
        if len(shapes) > 1:
            raise GoatError(
                f"collate: {k} has shapes {sorted(shapes)} in one batch; give a crop size"
            )
        fill = _np.zeros_like(ref)
        if k.startswith("lr_error"):
            # A confidence is undefined where a sample has none.
            fill[...] = _np.nan
        elif ref.dtype.kind == "f":
            # What "no ground truth" is in these samples (0, or NaN with invalid="nan").
            fill[...] = samples[have.index(True)]["meta"].get("no_ground_truth_value", 0.0)
        stacked = _np.stack([a if a is not None else fill for a in arrays])
        out[k] = torch.from_numpy(stacked) if torch is not None else stacked
        if not all(have):
            h = _np.array(have)
            out["has_" + k] = torch.from_numpy(h) if torch is not None else h
    out["meta"] = [s["meta"] for s in samples]
    out["skipped"] = skipped
    return out

"""goat_data.StereoDataset, StereoSampler, scan, read_sample and collate against the goat-*
tools and the exact ground truth of goat-synth, on every family goat-synth writes and on the
real samples in ../shared/data. No torch: workers are tested with multiprocessing (the
DataLoader checks run in the parity environment, tools/parity/dataloader_check.py)."""

import hashlib
import json
import multiprocessing as mp
import os
import pathlib
import pickle
import random
import re
import shutil
import warnings

import numpy as np
import pytest

import goat_data
from goat_data import shards
from test_goat_data import REPO, shared, tool

GOLDEN = pathlib.Path(__file__).parent / "golden" / "dataset.json"

# What each family's encoding can hold, in pixels: a decoded disparity is within this of
# goat-synth's exact one (float32 in the SceneFlow layout) for the same scene. A reader that
# used another scale (InStereo2K at 1024, FSD's packing at 256) is off by far more.
TOLERANCE = {
    "kitti": 1 / 256, "kitti2012": 1 / 256, "kitti2015": 1 / 256, "drivingstereo": 1 / 256,
    "argoverse": 1 / 256, "crestereo": 1 / 32, "instereo2k": 1 / 100, "middlebury2005": 0.5, "middlebury2003": 0.5,
    "middlebury2006": 0.5, "sintel": 1e-3, "fsd": 1e-3, "fallingthings": 0.05,
    "vkitti2": 0.05, "tartanair": 1e-3, "tartanair2": 1e-3, "spring": 1e-4, "booster": 1e-4,
    "synthiasf": 1e-3, "apolloscape": 1 / 200, "stereocarla": 0.01, "dynamicreplica": 0.02,
}


@pytest.fixture(scope="module")
def every_layout(tmp_path_factory):
    d = tmp_path_factory.mktemp("every")
    tool("goat-synth", "--out", d, "--count", 2, "--width", 160, "--height", 96,
         "--max-disparity", 30, "--seed", 5, "--layout", "all", "--quiet")
    return d


def digest(*arrays):
    h = hashlib.blake2b(digest_size=12)
    for a in arrays:
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def sample_digest(s):
    return digest(*(s[k] for k in sorted(s) if k != "meta"))


def test_scan_lists_what_goat_manifest_scan_lists(every_layout):
    want = [json.loads(line) for line in
            tool("goat-manifest", "scan", every_layout).stdout.splitlines() if line]
    got = goat_data.scan(every_layout)
    assert got == want and len(got) == 68
    kitti = [json.loads(line) for line in
             tool("goat-manifest", "scan", every_layout, "--layout", "kitti").stdout.splitlines()]
    assert goat_data.scan(every_layout, family="kitti") == kitti and len(kitti) == 6
    assert len(goat_data.scan(every_layout, family="goat-synth")) == 68
    assert len(goat_data.scan(every_layout, family="fallingthings")) == 2
    assert len(goat_data.scan(every_layout, family="goat-synth/sintel")) == 4
    with pytest.raises(goat_data.GoatError, match="unknown family"):
        goat_data.scan(every_layout, family="kitty")


def scene_index(ds):
    """goat-synth's scene index of each sample: its rank among its dataset's keys (scene i's
    names sort i-th in every layout; Sintel's two passes are one scene)."""
    keys = {}
    for i in range(len(ds)):
        r = ds.record(i)
        keys.setdefault(r["dataset"], set()).add(r["key"].replace("final_", "clean_"))
    ranks = {d: {k: n for n, k in enumerate(sorted(v))} for d, v in keys.items()}
    return [ranks[ds.record(i)["dataset"]][ds.record(i)["key"].replace("final_", "clean_")]
            for i in range(len(ds))]


def test_every_family_decodes_to_the_exact_disparity_and_its_golden_hashes(every_layout):
    """Each family's files read through its own encoding equal goat-synth's exact disparity
    within what the encoding holds, and every decoded array's hash is the pinned one."""
    ds = goat_data.StereoDataset(every_layout, invalid="nan")
    scene = scene_index(ds)
    truth = {}
    for i in range(len(ds)):
        r = ds.record(i)
        if r["dataset"] == "goat-synth/sceneflow":
            truth[scene[i]] = goat_data.read_disparity(every_layout / r["disp_left"])[0]
    assert sorted(truth) == [0, 1]
    hashes, checked = {}, set()
    for i in range(len(ds)):
        s = ds[i]
        key, family = s["meta"]["key"], s["meta"]["dataset"].split("/")[1]
        hashes[key] = sample_digest(s)
        if "gt_disp" not in s:
            assert family == "holopix50k"
            continue
        d, t = s["gt_disp"], truth[scene[i]]
        if d.shape != t.shape:
            continue
        valid = np.isfinite(d)
        assert np.array_equal(valid, s["valid"])
        err = np.abs(d[valid] - t[valid])
        tol = TOLERANCE.get(family, 1e-5)
        assert valid.sum() > 0.05 * d.size and err.max() <= tol, (key, err.max(), tol)
        checked.add(family)
    assert len(checked) >= 25, sorted(checked)
    if os.environ.get("GOAT_UPDATE_GOLDEN") == "1":
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps({"every_layout": hashes}, indent=1, sort_keys=True) + "\n")
    want = json.loads(GOLDEN.read_text())["every_layout"]
    assert hashes == want


def test_read_disparity_reads_each_family_encoding_as_the_dataset_does(every_layout, tmp_path):
    ds = goat_data.StereoDataset(every_layout, invalid="nan", occlusion=None)
    by_family = {}
    for i in range(len(ds)):
        r = ds.record(i)
        by_family.setdefault(r["dataset"].split("/")[1], r)
    n = 0
    for family, r in sorted(by_family.items()):
        if "disp_left" not in r:
            continue
        s = ds[ds.keys().index(r["key"])]
        got, _ = goat_data.read_disparity(every_layout / r["disp_left"], family=family,
                                          fx=r.get("fx"), baseline=r.get("baseline"),
                                          scale=r.get("disp_scale"))
        assert np.array_equal(np.isnan(got), np.isnan(s["gt_disp"])), family
        assert np.array_equal(np.nan_to_num(got), np.nan_to_num(s["gt_disp"])), family
        n += 1
    assert n >= 22
    # The traps: InStereo2K is /100 (torchvision divides by 1024), CREStereo /32.
    r = by_family["instereo2k"]
    raw, _ = goat_data.read_disparity(every_layout / r["disp_left"], encoding="png16", scale=1.0)
    d, _ = goat_data.read_disparity(every_layout / r["disp_left"], family="instereo2k")
    v = np.isfinite(d)
    assert np.allclose(raw[v] / 100, d[v]) and not np.allclose(raw[v] / 1024, d[v])
    # DrivingStereo: v / 256 at half size, v / 128 below `disparity-map-full-size` (its site).
    for sub, want in [("disparity-map-half-size", 5.0), ("disparity-map-full-size", 10.0)]:
        p = tmp_path / "test-disparity-map" / sub / "seq" / "0.png"
        p.parent.mkdir(parents=True)
        goat_data.write_disparity(p, np.full((4, 4), 5.0, np.float32))   # stores v = 5 * 256
        got, _ = goat_data.read_disparity(p, family="drivingstereo")
        assert got[0, 0] == want, sub
    with pytest.raises(goat_data.GoatError, match="needs fx"):
        goat_data.read_disparity(every_layout / by_family["vkitti2"]["disp_left"], family="vkitti2")
    # StereoCarla: one focal length, a baseline per right camera, which the caller names.
    sc = every_layout / by_family["stereocarla"]["disp_left"]
    with pytest.raises(goat_data.GoatError, match="needs baseline .StereoCarla"):
        goat_data.read_disparity(sc, family="stereocarla")
    d54, f = goat_data.read_disparity(sc, family="stereocarla", baseline=0.54)
    d27, _ = goat_data.read_disparity(sc, family="stereocarla", baseline=0.27)
    v = np.isfinite(d54)
    assert f == "depth-png-cm" and v.any() and np.allclose(d54[v], 2 * d27[v], rtol=1e-6)
    # Middlebury 2003: the scale is the scene's size (goat-synth's half-size `SynthiiiiH/`: 2).
    mb = every_layout / by_family["middlebury2003"]["disp_left"]
    d2, _ = goat_data.read_disparity(mb, family="middlebury2003")
    d4, _ = goat_data.read_disparity(mb, scale=4.0)
    v = np.isfinite(d2)
    assert v.any() and np.allclose(d2[v], 2 * d4[v])
    with pytest.raises(goat_data.GoatError, match="disp.*unknown encoding"):
        goat_data.read_disparity(every_layout / r["disp_left"], encoding="png17")


def test_masks_are_the_tools_masks(every_layout, tmp_path):
    """Both-view families: the STTR check of goat-occgen lr (and goat-occgen goat); dense one-view
    ground truth: goat-occgen left-only; Sintel: its own masks."""
    out = tmp_path / "lr"
    tool("goat-occgen", "lr", every_layout / "sceneflow", "--out", out, "--format", "npy",
         "--convention", "sttr", "--quiet")
    ds = goat_data.StereoDataset(every_layout / "sceneflow")
    for i in range(len(ds)):
        s = ds[i]
        rel = s["meta"]["files"]["disp_left"].relative_to(every_layout / "sceneflow")
        stem = str(rel).replace("disparity", "occlusion")[: -len(".pfm")]
        assert s["meta"]["occlusion"] == "sttr"
        assert np.array_equal(s["occu_left"], np.load(out / (stem + ".npy")))
        assert np.array_equal(s["occu_right"], np.load(out / (stem.replace("/left/", "/right/") + ".npy")))
    lo = tmp_path / "left-only"
    tool("goat-occgen", "left-only", every_layout / "fsd", "--out", lo, "--format", "npy", "--quiet")
    ds = goat_data.StereoDataset(every_layout / "fsd")
    for i in range(len(ds)):
        s = ds[i]
        rel = pathlib.Path(s["meta"]["files"]["disp_left"]).relative_to(every_layout / "fsd")
        assert s["meta"]["occlusion"] == "left-only"
        mask = lo / str(rel.with_suffix(".npy")).replace("disparity", "occlusion")
        assert np.array_equal(s["occu_left"], np.load(mask))
    sintel = goat_data.StereoDataset(every_layout, family="sintel")
    s = sintel[0]
    assert s["meta"]["occlusion"] == "files"
    assert np.array_equal(s["occu_left"], goat_data.read_mask(s["meta"]["files"]["occ_left"]))
    # KITTI's LiDAR-sparse ground truth gets no mask unless one is asked for by name (refused).
    kitti = goat_data.StereoDataset(every_layout, family="kitti")
    assert "occu_left" not in kitti[0] and kitti[0]["meta"]["occlusion"] == "none"
    with pytest.raises(goat_data.GoatError, match="sparse"):
        goat_data.StereoDataset(every_layout, family="kitti", occlusion="left-only")[0]


def test_real_samples_read_with_their_masks():
    """Every sample a scan finds in the shared data reads, equals the file readers, gets the
    masks its family's rule gives, and (for the samples known when this was written) decodes
    to the pinned hashes of every array; a folder added later is read, not pinned."""
    data = shared()
    hashes, pinned = {}, json.loads(GOLDEN.read_text()).get("real", {})
    n = 0
    for folder in sorted(p for p in data.iterdir() if p.is_dir()):
        recs = goat_data.scan(folder)
        if not recs:
            continue
        ds = goat_data.StereoDataset(folder, invalid="nan")
        assert len(ds) == len(recs)
        for i in range(len(ds)):
            s = ds[i]
            r = ds.record(i)
            assert s["img_left"].dtype == np.uint8 and s["img_left"].ndim == 3
            if "disp_left" in r:
                want, _ = goat_data.read_disparity(
                    folder / r["disp_left"], family=r["dataset"] if r.get("disp_format") else None,
                    scale=r.get("disp_scale"), fx=r.get("fx"), baseline=r.get("baseline"))
                assert np.array_equal(np.nan_to_num(want), np.nan_to_num(s["gt_disp"])), r["key"]
                assert s["valid"].sum() == np.isfinite(want).sum()
            if r["dataset"] == "middeval3":
                assert s["meta"]["occlusion"] == "files"
                lo = goat_data.StereoDataset(folder, occlusion="left-only")[i]
                assert lo["meta"]["occlusion"] == "left-only"
                assert 0 < lo["occu_left"].sum() < lo["occu_left"].size
            if r["dataset"] in ("kitti2015", "drivingstereo", "argoverse"):
                assert s["meta"]["occlusion"] == "none"
            hashes[f"{folder.name}/{r['key']}"] = sample_digest(s)
            n += 1
    assert n >= 8, n
    if os.environ.get("GOAT_UPDATE_GOLDEN") == "1":
        g = json.loads(GOLDEN.read_text())
        g["real"] = hashes
        GOLDEN.write_text(json.dumps(g, indent=1, sort_keys=True) + "\n")
        pinned = hashes
    assert len(pinned) >= 8
    for k, h in pinned.items():
        assert hashes.get(k) == h, k


def test_a_crop_alone_is_the_whole_frame_cropped(every_layout):
    """A crop without ``augment`` decodes only its window (docs/python.md): every array is the
    whole frame's, sliced where ``meta`` records the window, with the masks of every rule, on
    every goat-synth layout and the first samples of each shared real folder."""
    folders = [p for p in sorted(every_layout.iterdir()) if p.is_dir()]
    folders += [p for p in sorted(shared().iterdir()) if p.is_dir()]
    n = 0
    for folder in folders:
        for rec in goat_data.scan(folder)[:2]:
            for occlusion in ("auto", "sttr", "none"):
                whole = goat_data.read_sample(rec, root=folder, occlusion=occlusion)
                h, w = whole["img_left"].shape[:2]
                for seed, crop in enumerate([(h // 2 + 1, w // 3 + 1), (1, w), (h, 1)]):
                    got = goat_data.read_sample(rec, root=folder, occlusion=occlusion,
                                                crop=crop, seed=seed, epoch=seed * 5)
                    (win,) = got["meta"]["augmentation"]
                    assert (win["height"], win["width"]) == crop
                    y, x = win["y0"], win["x0"]
                    assert sorted(got) == sorted(whole), folder
                    for k in whole:
                        if k == "meta":
                            continue
                        want = whole[k][y:y + crop[0], x:x + crop[1]]
                        assert got[k].dtype == want.dtype and np.array_equal(
                            got[k], want, equal_nan=got[k].dtype.kind == "f"), (folder, k)
                    assert got["meta"]["epoch"] == seed * 5
                    meta = {k: v for k, v in got["meta"].items() if k not in ("augmentation", "epoch")}
                    assert meta == {k: v for k, v in whole["meta"].items()
                                    if k not in ("augmentation", "epoch")}
                    n += 1
    assert n >= 300, n


def read_items(state, items):
    ds = pickle.loads(state)
    return [sample_digest(s) for s in ds.__getitems__(items)]


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_workers_of_either_start_method_read_the_same_bytes(every_layout, method):
    ds = goat_data.StereoDataset(every_layout / "sceneflow", crop=(48, 64), seed=3, threads=2,
                                 augment={"ops": [{"op": "vertical_flip", "prob": 0.5}]})
    items = [(e, i) for e in (0, 1) for i in range(len(ds))]
    # The parent uses its Rust thread pool before forking: the children must not hang.
    want = [sample_digest(s) for s in ds.__getitems__(items)]
    state = pickle.dumps(ds)
    ctx = mp.get_context(method)
    with ctx.Pool(2) as pool:
        parts = [items[k::2] for k in range(2)]
        got = pool.starmap_async(read_items, [(state, p) for p in parts]).get(timeout=120)
    merged = dict(zip(parts[0], got[0])) | dict(zip(parts[1], got[1]))
    assert [merged[i] for i in items] == want
    # The epoch changes the crop; the thread count does not change the bytes.
    assert want[: len(ds)] != want[len(ds):]
    one = pickle.loads(state)
    assert [sample_digest(s) for s in goat_data.StereoDataset(
        every_layout / "sceneflow", crop=(48, 64), seed=3, threads=1,
        augment={"ops": [{"op": "vertical_flip", "prob": 0.5}]}).__getitems__(items)] == want
    assert sample_digest(one[(1, 1)]) == want[len(ds) + 1]


def test_a_resumed_epoch_reads_every_sample_once_at_any_world_size():
    n, seed, batch = 103, 11, 4
    rng = random.Random(5)
    for trial in range(5):
        seen = []
        world = [rng.choice([1, 2, 4]), 1, 3]
        state = None
        for phase, ws in enumerate(world):
            samplers = [goat_data.StereoSampler(n, seed=seed, rank=r, world_size=ws)
                        for r in range(ws)]
            for s in samplers:
                s.set_epoch(2)
                if state is not None:
                    s.load_state_dict(state)
            iters = [iter(s) for s in samplers]
            # A DataLoader with 4 workers and prefetch_factor 2 fetches 8 batches ahead: the
            # sampler gives them out, the loop consumes fewer.
            steps = rng.randint(0, len(samplers[0]) // batch) if phase < 2 else None
            fetched = [[next(it, None) for _ in range(8 * batch)] for it in iters]
            consumed = 0
            while steps is None or consumed < steps:
                got = []
                for r, it in enumerate(iters):
                    b = [fetched[r].pop(0) for _ in range(min(batch, len(fetched[r])))]
                    fetched[r].extend(x for x in [next(it, None) for _ in b] if x)
                    got.append([x for x in b if x])
                if not any(got):
                    break
                for r, b in enumerate(got):
                    seen.extend(i for e, i in b)
                    assert all(e == 2 for e, _ in b)
                    samplers[r].advance(len(b))
                consumed += 1
            state = samplers[0].state_dict()
            state = pickle.loads(pickle.dumps(state))
        counts = np.bincount(seen, minlength=n)
        padding = samplers[0].padding
        extra = np.bincount(padding, minlength=n) if padding else np.zeros(n, int)
        assert (counts == 1 + extra).all(), (trial, world, np.nonzero(counts != 1 + extra))
    # The order is a pure function of (seed, epoch).
    a = list(goat_data.StereoSampler(n, seed=1, rank=0, world_size=1))
    assert a == list(goat_data.StereoSampler(n, seed=1, rank=0, world_size=1))
    b = goat_data.StereoSampler(n, seed=1, rank=0, world_size=1)
    b.set_epoch(1)
    assert a != list(b) and sorted(i for _, i in a) == list(range(n))


def test_ranks_at_different_steps_resume_exactly_from_all_their_states():
    n, seed = 97, 4
    rng = random.Random(9)
    for trial in range(12):
        ws0 = rng.choice([2, 3, 4])
        drop_last = trial % 4 == 3
        seen, pads = [], set()
        states = None
        for phase, ws in enumerate([ws0, rng.choice([1, 2, 3]), 1]):
            samplers = [goat_data.StereoSampler(n, seed=seed, rank=r, world_size=ws,
                                                drop_last=drop_last) for r in range(ws)]
            for s in samplers:
                s.set_epoch(1)
                if states is not None:
                    s.load_state_dict(states)
            shares = [list(s) for s in samplers]
            pads.update(samplers[0].padding)
            # Each rank stops at its own step (not DDP's lock step); the last phase runs out.
            for r, share in enumerate(shares):
                k = len(share) if phase == 2 else rng.randint(0, len(share))
                seen.extend(i for _, i in share[:k])
                samplers[r].advance(k)
            states = pickle.loads(pickle.dumps([s.state_dict() for s in samplers]))
            rng.shuffle(states)
        counts = np.bincount(seen, minlength=n)
        if drop_last:
            # Samples dropped at a phase's end are never read that epoch; none twice.
            assert counts.max() == 1, (trial, np.nonzero(counts > 1))
        else:
            assert counts.min() >= 1, (trial, np.nonzero(counts == 0))
            # Beyond once, only padding (the rest's first samples at each phase's end).
            again = set(np.nonzero(counts > 1)[0].tolist())
            assert again <= pads, (trial, again - pads)
    # The library's dealing of a rest with holes, against its definition: the positions not
    # consumed, padded with their own first ones (or cut, drop_last), rank r taking every
    # world_size-th from r.
    for n, start, extra, ws, dl in [(10, 0, [], 3, False), (10, 7, [9], 4, False),
                                    (11, 2, [4, 5, 9], 3, True), (5, 4, [], 4, False),
                                    (0, 0, [], 2, False), (9, 9, [], 2, False),
                                    (12, 1, [2, 3, 11], 5, False)]:
        order = goat_data._native.epoch_share(n, 2, 5, True, 0, 0, 1)[0]
        rest = [p for p in range(start, n) if p not in extra]
        cut = len(rest) % ws
        pad = [] if not cut or dl else [rest[i % len(rest)] for i in range(ws - cut)]
        dealt = (rest[:len(rest) - cut] if cut and dl else rest) + pad
        for r in range(ws):
            native = goat_data._native.epoch_share(n, 2, 5, True, start, r, ws, dl, extra)
            assert native == ([order[p] for p in dealt[r::ws]], [order[p] for p in pad]), (n, start)
        share = len(dealt) // ws
        counts = [(r * 3 + 1) % (share + 1) for r in range(ws)]
        taken = set(extra) | {p for r in range(ws) for p in dealt[r::ws][:counts[r]]}
        at = start
        while at in taken:
            at += 1
        assert goat_data._native.epoch_position(n, start, extra, counts, ws, dl) == (
            at, sorted(p for p in taken if p > at)), (n, start, extra, ws)
    with pytest.raises(goat_data.GoatError, match="distinct, sorted"):
        goat_data._native.epoch_share(10, 2, 5, True, 3, 0, 1, False, [5, 4])
    with pytest.raises(goat_data.GoatError, match="share of"):
        goat_data._native.epoch_position(10, 0, [], [6, 0], 2, False)


def test_a_position_with_holes_is_a_version_an_older_reader_refuses():
    ss = [goat_data.StereoSampler(10, seed=0, rank=r, world_size=2) for r in range(2)]
    ss[0].advance(3)
    t = goat_data.StereoSampler(10, seed=0, rank=0, world_size=1)
    t.load_state_dict([s.state_dict() for s in ss])
    held = t.state_dict()
    assert held["version"] == 2 and held["extra"], held
    assert ss[1].state_dict()["version"] == 1  # lock step, no holes: as before
    u = goat_data.StereoSampler(10, seed=0, rank=0, world_size=1)
    u.load_state_dict(held)
    assert sorted(list(u)) == sorted(list(t)) and len(u) == len(list(u))


def test_a_rank_advanced_past_its_share_saves_a_state_that_merges():
    ss = [goat_data.StereoSampler(4, seed=0, rank=r, world_size=2) for r in range(2)]
    for s in ss:
        list(s)
        s.advance(3)  # a whole batch past a share of 2
    t = goat_data.StereoSampler(4, seed=0, rank=0, world_size=1)
    t.load_state_dict([s.state_dict() for s in ss])
    assert len(t) == 0 == len(list(t))
    with pytest.raises(goat_data.GoatError):
        goat_data.StereoSampler(-1)
    with pytest.raises(goat_data.GoatError):
        goat_data.StereoSampler(1.5)


def test_hostile_lists_of_rank_states_are_refused():
    samplers = [goat_data.StereoSampler(20, seed=1, rank=r, world_size=3) for r in range(3)]
    for r, s in enumerate(samplers):
        s.advance(r + 1)
    states = [s.state_dict() for s in samplers]
    t = goat_data.StereoSampler(20, seed=1, rank=0, world_size=2)
    t.load_state_dict(states)
    assert len(t) == (20 - 6 + 1) // 2
    for bad in [[], states[:2], states + [states[0]], [states[0]] * 3,
                [{**states[0], "world_size": 10**12}],
                [{**st, "basis": np.array([0, 0])} for st in states],
                [*states[:2], {**states[2], "rank_consumed": 19}],
                [*states[:2], {**states[2], "fingerprint": "a" * 64}],
                [*states[:2], {**states[2], "drop_last": np.array([False, True])}],
                [*states[:2], {**states[2], "basis": [1, []]}],
                [*states[:2], {**states[2], "epoch": 3}],
                [*states[:2], {**states[2], "rank_consumed": 1.0}],
                [*states[:2], {**states[2], "rank": None}],
                [*states[:2], {**states[2], "world_size": 4}],
                [{**st, "basis": [0, [5, 3]]} for st in states],
                [{**st, "basis": [0, [25]]} for st in states],
                [{**st, "basis": "x"} for st in states],
                [{**st, "extra": [0]} for st in states], [None, None, None]]:
        with pytest.raises(goat_data.GoatError):
            t.load_state_dict(bad)
    for bad in [{**states[0], "extra": [1, 1]}, {**states[0], "extra": [99]},
                {**states[0], "extra": "12"}, {**states[0], "extra": [9]},
                {**states[0], "fingerprint": np.array([1, 2])}]:
        with pytest.raises(goat_data.GoatError):
            t.load_state_dict(bad)


def test_hostile_sampler_states_are_refused(every_layout):
    ds = goat_data.StereoDataset(every_layout / "sceneflow")
    s = goat_data.StereoSampler(ds, seed=1, rank=0, world_size=1)
    good = s.state_dict()
    other = goat_data.StereoSampler(goat_data.StereoDataset(every_layout / "kitti"), seed=1,
                                    rank=0, world_size=1)
    with pytest.raises(goat_data.GoatError):
        other.load_state_dict(good)
    for bad in [None, [], {**good, "consumed": -1}, {**good, "consumed": 10**9},
                {**good, "consumed": 1.5}, {**good, "version": 99}, {**good, "seed": 2},
                {**good, "length": good["length"] + 1}, {**good, "epoch": "0"},
                {**good, "fingerprint": "0" * 64}, {**good, "consumed": True}]:
        with pytest.raises(goat_data.GoatError):
            s.load_state_dict(bad)
    s.load_state_dict(good)
    with pytest.raises(goat_data.GoatError):
        goat_data.StereoSampler(10, rank=3, world_size=3)
    for kwargs in [{"rank": True, "world_size": 2}, {"rank": 0, "world_size": 2.0},
                   {"seed": -1, "rank": 0, "world_size": 1}]:
        with pytest.raises(goat_data.GoatError):
            goat_data.StereoSampler(10, **kwargs)
    with pytest.raises(goat_data.GoatError):
        s.advance(-5)
    with pytest.raises(TypeError):
        ds[1.5]
    with pytest.raises(IndexError):
        ds.record(-10)
    # A loaded position survives the set_epoch of its own epoch (the usual loop), not another.
    t = goat_data.StereoSampler(10, seed=1, rank=0, world_size=2)
    t.set_epoch(3)
    t.advance(2)
    state = t.state_dict()
    u = goat_data.StereoSampler(10, seed=1, rank=0, world_size=1)
    u.load_state_dict(state)
    u.set_epoch(3)
    assert len(u) == len(list(u)) == 6
    u.set_epoch(3)
    assert len(u) == 10
    for w in [float("nan"), float("inf"), -1, 0, True]:
        with pytest.raises(goat_data.GoatError, match="weight"):
            goat_data.StereoDataset([(every_layout / "sceneflow", w)])


def test_a_mixture_is_goat_shards_mixture(every_layout, tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    a.write_text(tool("goat-manifest", "scan", every_layout, "--layout", "sceneflow").stdout)
    b.write_text(tool("goat-manifest", "scan", every_layout, "--layout", "kitti").stdout)
    out = tmp_path / "shards"
    tool("goat-shards", "write", every_layout, "--out", out, "--mix", f"{a}:0.75",
         "--mix", f"{b}:0.25", "--mix-samples", 20, "--quiet")
    ds = goat_data.StereoDataset([(a, 0.75), (b, 0.25)], root=every_layout, length=20)
    keys = ds.keys()
    assert len(keys) == 20 and any(k.endswith("_r1") for k in keys)
    recorded = [s["json"]["key"] for s in shards.ShardDataset(out, goat=False)]
    assert recorded == keys
    kitti = sum(1 for i in range(20) if "kitti" in ds.record(i)["dataset"])
    assert abs(kitti - 5) <= 1
    # One key twice (the same layout under two roots) is refused: its randomness is by key.
    with pytest.raises(goat_data.GoatError, match="two samples have the key"):
        goat_data.StereoDataset([(a, 1), (a, 1)], root=every_layout)
    # A mixed batch: KITTI has no occlusion; collate fills it and says where.
    mixed = goat_data.StereoDataset([(a, 0.5), (b, 0.5)], root=every_layout, crop=(32, 48))
    batch = goat_data.collate(mixed.__getitems__(range(4)))
    assert batch["occu_left"].shape[0] == 4 and batch["has_occu_left"].tolist().count(True) == 2
    assert len(batch["meta"]) == 4 and batch["skipped"] == []
    # A missing disparity is filled with the samples' "no ground truth" value.
    holo = goat_data.StereoDataset(every_layout, family="holopix50k", invalid="nan")
    kit = goat_data.StereoDataset(every_layout, family="goat-synth/kitti2015", invalid="nan")
    batch = goat_data.collate([kit[0], holo[0]])
    assert np.isnan(batch["gt_disp"][1]).all() and batch["has_gt_disp"].tolist() == [True, False]
    # The native reader's fill value is the one meta names, and a bad one is refused before
    # the read, also for a sample without disparity (a review found both otherwise).
    native = kit._native.get(0, 0, "inf")
    assert native["meta"]["no_ground_truth_value"] == float("inf")
    assert np.isinf(native["gt_disp"][~native["valid"]]).all() and (~native["valid"]).any()
    for bad in ("bogus", "Zero"):
        with pytest.raises(goat_data.GoatError, match="choose"):
            holo._native.get(0, 0, bad)
        with pytest.raises(goat_data.GoatError, match="choose"):
            holo._native.get_many([(0, 0)], bad)


def test_bad_samples_raise_naming_the_file_or_are_skipped_and_listed(every_layout, tmp_path):
    root = tmp_path / "tree"
    shutil.copytree(every_layout / "sceneflow", root)
    ds = goat_data.StereoDataset(root)
    bad = pathlib.Path(ds[1]["meta"]["files"]["left"])
    bad.write_bytes(bad.read_bytes()[:100])
    with pytest.raises(goat_data.GoatError, match=re.escape(str(bad))):
        ds[1]
    skip = goat_data.StereoDataset(root, on_error="skip")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        out = skip.__getitems__([0, 1, (1, 0)])
    assert isinstance(out[1], goat_data.Skipped) and str(bad) in out[1].error
    assert [e[0] for e in skip.errors] == [1]
    batch = goat_data.collate(out)
    assert batch["img_left"].shape[0] == 2 and batch["skipped"][0].index == 1
    assert [m["epoch"] for m in batch["meta"]] == [0, 1]
    # Nothing outside the root is read: a symlink out of the tree is left out with a warning,
    # a manifest that names a path outside is refused.
    outside = tmp_path / "outside.png"
    shutil.copy(every_layout / pathlib.Path(goat_data.scan(every_layout)[0]["left"]), outside)
    link = pathlib.Path(ds[0]["meta"]["files"]["left"])
    link.unlink()
    link.symlink_to(outside)
    with pytest.warns(UserWarning, match="outside the dataset root"):
        fewer = goat_data.StereoDataset(root)
    assert len(fewer) == len(ds) - 1
    with pytest.warns(UserWarning, match=re.escape(str(link))):
        rec = dict(goat_data.scan(root)[0], left="../outside.png")
    m = tmp_path / "m.jsonl"
    m.write_text(json.dumps(rec) + "\n")
    with pytest.raises(goat_data.GoatError, match="outside the dataset root"):
        goat_data.StereoDataset(m, root=root)[0]
    assert goat_data.StereoDataset(m, root=root, allow_outside_root=True)[0]["img_left"].size
    # A FIFO in the tree is never opened (reading one blocks): named, its sample left out.
    link.unlink()
    shutil.copy(outside, link)
    fifo = pathlib.Path(ds.record(1)["right"])
    fifo = root / fifo if not fifo.is_absolute() else fifo
    fifo.unlink()
    os.mkfifo(fifo)
    with pytest.warns(UserWarning, match=re.escape(f"{fifo}: not a regular file")):
        assert len(goat_data.StereoDataset(root)) == len(ds) - 1
    for kwargs in [{"occlusion": "magic"}, {"invalid": "inf"}, {"threads": 0},
                   {"on_error": "ignore"}, {"convention": "kitti"}, {"crop": (0, 8)}]:
        with pytest.raises(goat_data.GoatError):
            goat_data.StereoDataset(every_layout / "kitti", **kwargs)
    with pytest.raises(IndexError):
        goat_data.StereoDataset(every_layout / "kitti")[99]


def test_read_sample_reads_a_scanned_record(every_layout):
    rec = goat_data.scan(every_layout / "middlebury")[0]
    s = goat_data.read_sample(rec, root=every_layout / "middlebury", crop=(32, 32), seed=4, epoch=2)
    ds = goat_data.StereoDataset(every_layout / "middlebury", crop=(32, 32), seed=4)
    assert sample_digest(s) == sample_digest(ds[(2, 0)])
    assert s["meta"]["augmentation"][0]["op"] == "random_crop"
    assert s["img_left"].shape == (32, 32, 3) and s["gt_disp"].dtype == np.float32


def test_pseudo_masks_come_with_their_confidence_from_raw_trees_and_shards(tmp_path):
    """A KITTI tree that goat-occgen goat gave pseudo masks in place: the dataset reads each
    frame's mask and its lr_error (float32, NaN where undefined) through every augmentation
    as the mask is moved, the shards carry the same arrays, and collate fills a sample without
    one with NaN."""
    tool("goat-synth", "--out", tmp_path, "--count", 2, "--width", 160, "--height", 96,
         "--max-disparity", 30, "--layout", "kitti", "--quiet")
    root = tmp_path / "kitti_2015"
    (tmp_path / "kitti").rename(root)
    tool("goat-occgen", "goat", "kitti2015", root, "--out", tmp_path, "--quiet")
    ds = goat_data.StereoDataset(root, split="training")
    assert len(ds) == 2
    for i in range(len(ds)):
        s = ds[i]
        assert s["meta"]["occlusion"] == "files"
        name = pathlib.Path(s["meta"]["files"]["left"]).with_suffix(".npy").name
        want = np.load(root / "training" / "lr_error" / name)
        got = s["lr_error_left"]
        assert got.dtype == np.float32 and got.shape == want.shape
        assert np.array_equal(np.isnan(got), np.isnan(want))
        assert np.array_equal(got[~np.isnan(got)], want[~np.isnan(want)])
        assert np.isnan(got).any() and (got[~np.isnan(got)] >= 0).all()
        mask = np.load(root / "training" / "occ" / name)
        assert np.array_equal(s["occu_left"], mask)
    # A crop moves the confidence with the mask.
    cropped = goat_data.StereoDataset(root, split="training", crop=(48, 64), seed=3)[0]
    assert cropped["lr_error_left"].shape == (48, 64) == cropped["occu_left"].shape
    # collate: a sample without a confidence gets NaN there.
    plain = dict(cropped)
    del plain["lr_error_left"]
    batch = goat_data.collate([cropped, plain])
    assert np.isnan(np.asarray(batch["lr_error_left"][1])).all()
    assert list(np.asarray(batch["has_lr_error_left"])) == [True, False]
    # The shards carry it as the dataset reads it.
    out = tmp_path / "shards"
    tool("goat-shards", "write", root, "--out", out, "--quiet")
    shard_samples = shards.ShardSamples(out)
    samples = {shard_samples[i]["key"]: shard_samples[i] for i in range(len(shard_samples))}
    for i in range(len(ds)):
        s = ds[i]
        sh = samples[s["meta"]["key"]]
        assert np.array_equal(np.isnan(sh["lr_error_left"]), np.isnan(s["lr_error_left"]))
        ok = ~np.isnan(s["lr_error_left"])
        assert np.array_equal(sh["lr_error_left"][ok], s["lr_error_left"][ok])


def test_read_disparity_by_family_knows_the_release_camera():
    """TartanAir's release has one camera (320 px, 0.25 m): ``family="tartanair"`` needs no
    numbers, and gives 80 / z of the real depth file; a family whose camera varies asks for it,
    naming the encoding."""
    p = shared() / "tartanair" / "000000" / "000000_left_depth.npy"
    d, fmt = goat_data.read_disparity(p, family="tartanair")
    z = np.load(p)
    ok = np.isfinite(z) & (z > 0)
    assert fmt == "depth-npy" and ok.sum() > 100_000
    assert np.allclose(d[ok], 80.0 / z[ok], rtol=1e-6)
    with pytest.raises(goat_data.GoatError, match="reading it as vkitti2-depth needs fx"):
        goat_data.read_disparity(p, family="vkitti2")

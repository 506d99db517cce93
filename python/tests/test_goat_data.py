"""The Python package against the goat-* tools (same inputs, same outputs) on goat-synth data
and on the real samples in ../shared/data (absent: skipped, except under CI=true where that
fails). Binaries come from GOAT_BIN (default target/debug, which `cargo test` builds)."""

import glob
import json
import os
import pathlib
import subprocess
import sys
import tarfile

import numpy as np
import pytest

import goat_data
from goat_data import shards

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools" / "reference"))
from sttr_rule import find_occ_mask as sttr_find_occ_mask  # noqa: E402
BIN = pathlib.Path(os.environ.get("GOAT_BIN", REPO / "target" / "debug"))
SHARED = pathlib.Path(os.environ.get("GOAT_SHARED_DATA", REPO.parent / "shared" / "data"))


def tool(name, *args, check=True):
    r = subprocess.run([str(BIN / name), *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"{name} {args}: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
    return r


def shared():
    if (SHARED / "SOURCES.tsv").is_file():
        return SHARED
    if os.environ.get("CI") == "true":
        raise AssertionError(f"CI=true but the shared samples are missing at {SHARED}")
    pytest.skip(f"no shared data at {SHARED}")


def read_pfm(path):
    """A plain PFM reader (STTR's and GOAT's rule: rows stored bottom to top)."""
    with open(path, "rb") as f:
        kind = f.readline().strip()
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(), "<f4" if scale < 0 else ">f4")
    c = 3 if kind == b"PF" else 1
    return np.flipud(data[: w * h * c].reshape(h, w, c)[..., 0]).astype(np.float32)


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    d = tmp_path_factory.mktemp("synth")
    tool("goat-synth", "--out", d, "--count", 3, "--width", 160, "--height", 96,
         "--max-disparity", 30, "--seed", 5, "--quiet")
    return d


def test_read_disparity_matches_a_plain_pfm_reader_on_real_data():
    data = shared()
    files = sorted(glob.glob(str(data / "**" / "*.pfm"), recursive=True))
    assert len(files) >= 5
    for f in files:
        want = read_pfm(f)
        got, fmt = goat_data.read_disparity(f)
        assert fmt == "pfm" and got.dtype == np.float32 and got.shape == want.shape
        finite = np.isfinite(want)
        assert np.array_equal(got[finite], want[finite]), f
        assert np.isnan(got[~finite]).all()
        inf, _ = goat_data.read_disparity(f, invalid="inf")
        assert np.isinf(inf[~finite]).all()
    print(f"checked {len(files)} PFM files")


def test_kitti_png_matches_its_definition_on_real_data():
    data = shared()
    files = sorted(glob.glob(str(data / "kitti2015" / "**" / "disp_occ_0" / "*.png"), recursive=True))
    assert files
    from PIL import Image

    for f in files:
        raw = np.array(Image.open(f)).astype(np.float32)
        got, fmt = goat_data.read_disparity(f, invalid="zero")
        assert fmt == "kitti-png"
        assert np.array_equal(got, raw / 256.0)
    print(f"checked {len(files)} KITTI PNG files")


@pytest.mark.parametrize("ext", ["pfm", "png", "npy", "exr"])
def test_disparity_round_trips(tmp_path, ext):
    rng = np.random.default_rng(1)
    d = (rng.random((37, 53)) * 100).astype(np.float32)
    d[3, 4] = np.nan
    d[5, 6] = np.inf
    if ext == "png":
        d = np.where(np.isfinite(d), np.round(d * 256) / 256, d).astype(np.float32)
    p = tmp_path / f"d.{ext}"
    goat_data.write_disparity(p, d)
    back, _ = goat_data.read_disparity(p)
    assert np.isnan(back[3, 4]) and np.isnan(back[5, 6])
    finite = np.isfinite(d)
    assert np.array_equal(back[finite], d[finite])


def test_masks_round_trip(tmp_path):
    m = np.random.default_rng(2).random((21, 34)) > 0.5
    for ext in ["npy", "png"]:
        goat_data.write_mask(tmp_path / f"m.{ext}", m)
        assert np.array_equal(goat_data.read_mask(tmp_path / f"m.{ext}"), m)
    with pytest.raises(goat_data.GoatError, match="extension"):
        goat_data.write_mask(tmp_path / "m.txt", m)


def test_occlusion_is_bit_exact_with_goat_occgen(synth, tmp_path):
    n = 0
    for convention in ["sttr", "middlebury"]:
        out = tmp_path / convention
        tool("goat-occgen", "lr", synth, "--out", out, "--convention", convention,
             "--format", "npy", "--quiet")
        for left in sorted(glob.glob(str(synth / "sceneflow/disparity/TRAIN/A/0000/left/*.pfm"))):
            right = left.replace("/left/", "/right/")
            dl, _ = goat_data.read_disparity(left)
            dr, _ = goat_data.read_disparity(right)
            ol, orr = goat_data.occlusion(dl, dr, convention=convention)
            rel = pathlib.Path(left).relative_to(synth)
            stem = str(rel).replace("disparity", "occlusion")[: -len(".pfm")]
            assert np.array_equal(ol, np.load(out / (stem + ".npy"))), stem
            assert np.array_equal(orr, np.load(out / (stem.replace("/left/", "/right/") + ".npy")))
            ll, lr = goat_data.labels(dl, dr, convention=convention)
            assert np.array_equal(ol, (ll == 2) | (ll == 3))
            n += 1
    assert n == 6


def test_occlusion_reads_strided_and_fortran_arrays_as_contiguous_ones():
    # The native module reads C-contiguous arrays in place and copies others (a Fortran-ordered
    # buffer read as rows would give other labels); the public wrapper makes arrays
    # C-contiguous first, so the native functions are called directly here.
    from goat_data import _native
    rng = np.random.default_rng(5)
    dl, dr = ((rng.random((12, 30)) * 8).astype(np.float32) for _ in range(2))
    dl[rng.random(dl.shape) < 0.1] = np.nan
    dr[rng.random(dr.shape) < 0.1] = -np.inf
    for convention in ["sttr", "middlebury"]:
        want = goat_data.labels(dl, dr, convention=convention)
        wide_l, wide_r = np.zeros((12, 60), np.float32), np.zeros((12, 60), np.float32)
        wide_l[:, ::2], wide_r[:, ::2] = dl, dr
        for a, b in [(np.asfortranarray(dl), np.asfortranarray(dr)),
                     (wide_l[:, ::2], wide_r[:, ::2]),
                     (dl, np.asfortranarray(dr))]:
            for f in (goat_data.labels, _native.labels):
                got = f(a, b, convention=convention)
                assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    # The metrics' inputs too (copied in row-major order whatever their layout).
    assert _native.epe(np.asfortranarray(dl), np.asfortranarray(dr)) == _native.epe(dl, dr)
    with pytest.raises(goat_data.GoatError, match="right"):
        goat_data.occlusion(dl, dr[:, :-1])
    # A broadcast view stands for more elements than its buffer holds: its copy is held to the
    # library's allocation limit (2 GiB of float32 asked, 1 GiB allowed) instead of aborting.
    huge = np.broadcast_to(np.float32(1), (1, 2**29))
    for f in (lambda: _native.occlusion(huge, huge), lambda: _native.epe(huge, huge)):
        with pytest.raises(goat_data.GoatError, match="copy of the array needs 2147483648 bytes"):
            f()


def test_occlusion_sttr_equals_sttrs_rule_on_the_real_sceneflow_pair():
    data = shared() / "sceneflow" / "A-0032-0006"
    dl = read_pfm(data / "disparity" / "left" / "A-0032-0006.pfm")
    dr = read_pfm(data / "disparity" / "right" / "A-0032-0006.pfm")
    want_l, want_r = sttr_find_occ_mask(dl.astype(np.float64), dr.astype(np.float64))
    got_l, got_r = goat_data.occlusion(dl, dr, convention="sttr")
    assert np.array_equal(got_l, want_l) and np.array_equal(got_r, want_r)
    # And the masks STTR ships for that frame.
    shipped = goat_data.read_mask(data / "occlusion" / "left" / "A-0032-0006.png")
    assert np.array_equal(got_l, shipped)


def test_metrics_equal_goat_eval(synth, tmp_path):
    rng = np.random.default_rng(3)
    pred_dir = tmp_path / "pred"
    pred_dir.mkdir()
    gts = sorted(glob.glob(str(synth / "kitti/training/disp_occ_0/*.png")))
    preds = {}
    for g in gts:
        gt, _ = goat_data.read_disparity(g)
        p = np.where(np.isfinite(gt), gt, 10.0) + rng.normal(0, 2.5, gt.shape).astype(np.float32)
        name = pathlib.Path(g).stem
        goat_data.write_disparity(pred_dir / f"{name}.pfm", p.astype(np.float32))
        preds[name] = (p.astype(np.float32), gt)
    rows = {}
    for bench in ["generic", "kitti2015"]:
        r = tool("goat-eval", "disp", pred_dir, synth / "kitti/training/disp_occ_0",
                 "--benchmark", bench, "--format", "json")
        for row in json.loads(r.stdout)["rows"]:
            rows.setdefault(row["name"], {}).update(row)
    for name, (p, gt) in preds.items():
        assert goat_data.epe(p, gt) == pytest.approx(rows[name]["epe"], abs=1e-9)
        assert goat_data.bad(p, gt, 3.0) == pytest.approx(rows[name]["bad3"], abs=1e-9)
        assert goat_data.kitti_d1(p, gt) == pytest.approx(rows[name]["d1-all"], abs=1e-9)
    # Middlebury evaldisp and occlusion scores.
    mb = synth / "middlebury/training/Synth0000"
    gt, _ = goat_data.read_disparity(mb / "disp0GT.pfm")
    p = gt + rng.normal(0, 1.5, gt.shape).astype(np.float32)
    goat_data.write_disparity(tmp_path / "mb.pfm", p)
    r = json.loads(tool("goat-eval", "disp", tmp_path / "mb.pfm", mb / "disp0GT.pfm",
                        "--benchmark", "middlebury", "--format", "json").stdout)["rows"][0]
    m = goat_data.middlebury_evaldisp(p, gt, max_disp=99999)
    assert m["bad"] == pytest.approx(r["bad2-all"], abs=1e-9)
    assert m["avg_err"] == pytest.approx(r["avgerr-all"], abs=1e-9)
    occ_a = tmp_path / "a.npy"
    occ_b = tmp_path / "b.npy"
    a = rng.random(gt.shape) > 0.8
    b = rng.random(gt.shape) > 0.7
    goat_data.write_mask(occ_a, a)
    goat_data.write_mask(occ_b, b)
    r = json.loads(tool("goat-eval", "occ", occ_a, occ_b, "--format", "json").stdout)["rows"][0]
    s = goat_data.occlusion_scores(a, b)
    assert s["iou_occluded"] == pytest.approx(r["iou-occ"], abs=1e-12)
    assert s["precision"] == pytest.approx(r["precision"], abs=1e-12)


PIPELINE = {"ops": [{"op": "chromatic", "asymmetric_prob": 0.5},
                    {"op": "vertical_flip", "prob": 0.5},
                    {"op": "random_crop", "size": [64, 128]}]}


def test_augment_is_goat_shards_augmentation_and_shards_read_as_goat_samples(synth, tmp_path):
    pipe = tmp_path / "p.json"
    pipe.write_text(json.dumps(PIPELINE))
    out = tmp_path / "shards"
    tool("goat-shards", "write", synth, "--out", out, "--augment", pipe, "--copies", 1,
         "--seed", 9, "--quiet")
    aug = goat_data.Augment(PIPELINE, seed=9)
    n = 0
    for s in shards.ShardDataset(out, goat=False):
        meta = s["json"]
        src = meta["source"]
        if not (src.get("disp_left") and src.get("disp_right")):
            continue
        left = goat_data.read_image(synth / src["left"])
        right = goat_data.read_image(synth / src["right"])
        dl, _ = goat_data.read_disparity(synth / src["disp_left"])
        dr, _ = goat_data.read_disparity(synth / src["disp_right"])
        ol, orr = goat_data.occlusion(dl, dr, "sttr")
        sample = {"left": left, "right": right, "disp": dl, "disp_right": dr,
                  "occ": ol, "occ_right": orr}
        got, params = aug.apply(sample, meta["key"] + "/copy0")
        assert params == meta["augmentation"]
        assert np.array_equal(got["left"], s["left.png"])
        assert np.array_equal(got["right"], s["right.png"])
        assert np.array_equal(np.nan_to_num(got["disp"], nan=0.0), s["disp.npy"])
        assert np.array_equal(got["occ"], s["occ.npy"])
        n += 1
    assert n >= 3
    # The same shards as GOAT's sample dicts.
    samples = list(shards.ShardDataset(out))
    assert len(samples) == json.loads((out / "index.json").read_text())["samples"]
    for g in samples:
        assert g["img_left"].dtype == np.float32 and g["img_left"].shape[2] == 3
        assert g["gt_disp"].shape == g["img_left"].shape[:2]
        if "occu_left" in g:
            assert g["occu_left"].dtype == np.bool_


def test_shard_readers_split_the_shards_between_ranks(synth, tmp_path, monkeypatch):
    out = tmp_path / "shards"
    tool("goat-shards", "write", synth, "--out", out, "--max-samples", 2, "--quiet")
    everything = [s["key"] for s in shards.ShardDataset(out)]
    assert len(everything) >= 4
    seen = []
    for rank in range(2):
        monkeypatch.setenv("RANK", str(rank))
        monkeypatch.setenv("WORLD_SIZE", "2")
        seen += [s["key"] for s in shards.ShardDataset(out)]
    assert sorted(seen) == sorted(everything)


def test_hostile_files_raise_and_never_crash():
    bad = sorted(glob.glob(str(REPO / "crates" / "goat-data" / "tests" / "bad" / "*")))
    assert len(bad) >= 20
    raised = 0
    for f in bad:
        for read in (goat_data.read_disparity, goat_data.read_mask, goat_data.read_image):
            try:
                read(f)
            except (goat_data.GoatError, OSError) as e:
                assert str(e), f
                raised += 1
    assert raised >= len(bad)
    with pytest.raises(goat_data.GoatError, match="truncated|short|payload|length"):
        bad_pfm = REPO / "crates" / "goat-data" / "tests" / "bad"
        candidates = [p for p in bad_pfm.glob("*.pfm")]
        assert candidates
        for p in candidates:
            goat_data.read_disparity(p)
    print(f"{len(bad)} hostile files, {raised} clean errors")


def test_errors_name_the_file(tmp_path):
    p = tmp_path / "x.pfm"
    p.write_bytes(b"Pf\n4 4\n-1.0\n\x00\x00")
    with pytest.raises(goat_data.GoatError) as e:
        goat_data.read_disparity(p)
    assert str(p) in str(e.value)
    with pytest.raises(OSError):
        goat_data.read_disparity(tmp_path / "missing.pfm")
    with pytest.raises(goat_data.GoatError, match="convention"):
        goat_data.occlusion(np.zeros((2, 2)), np.zeros((2, 2)), convention="nope")


def test_random_access_reads_each_sample_from_its_offsets(synth, tmp_path):
    out = tmp_path / "shards"
    tool("goat-shards", "write", synth, "--out", out, "--max-samples", 4, "--quiet")
    streamed = list(shards.ShardDataset(out, goat=False))
    samples = shards.ShardSamples(out, goat=False, verify=True)
    assert len(samples) == len(streamed) >= 6
    for i in reversed(range(len(samples))):
        got, want = samples[i], streamed[i]
        assert got["__key__"] == want["__key__"]
        assert set(got) == set(want)
        for k in want:
            if isinstance(want[k], np.ndarray):
                assert np.array_equal(got[k], want[k]), (i, k)
    # A changed byte in a member is caught by the sample's hash.
    rec = samples._where[0][1]
    field, offset, size = rec["members"][0]
    shard = samples._where[0][0]
    b = bytearray(open(shard, "rb").read())
    b[offset + size // 2] ^= 1
    open(shard, "wb").write(bytes(b))
    with pytest.raises(ValueError, match="hash"):
        shards.ShardSamples(out, verify=True)[0]


def test_hostile_shard_listings_raise_clean_errors(synth, tmp_path):
    out = tmp_path / "shards"
    tool("goat-shards", "write", synth, "--out", out, "--max-samples", 4, "--quiet")
    listing = out / "shard-000000.tar.samples.json"
    good = listing.read_text()
    edits = {
        "beyond the shard": lambda v: v["samples"][0].update(offset=10**15),
        "integers": lambda v: v["samples"][0].update(offset=-5),
        "outside its sample": lambda v: v["samples"][0]["members"][0].__setitem__(1, 10**9),
        "field": lambda v: v["samples"][0]["members"][0].__setitem__(0, "../../x.png"),
        "sample records": lambda v: v.update(samples=[]),
        "hash algorithm": lambda v: v.update(hash_algorithm="none"),
    }
    for want, edit in edits.items():
        v = json.loads(good)
        edit(v)
        listing.write_text(json.dumps(v))
        with pytest.raises(ValueError, match=want):
            shards.ShardSamples(out)
    listing.write_text(good)
    index = json.loads((out / "index.json").read_text())
    for name in ["../x.tar", "/etc/passwd"]:
        bad = json.loads(json.dumps(index))
        bad["shards"][0]["name"] = name
        (out / "index.json").write_text(json.dumps(bad))
        with pytest.raises(ValueError, match="plain file name"):
            shards.ShardSamples(out)
        with pytest.raises(ValueError, match="plain file name"):
            shards.ShardDataset(out)
    (out / "index.json").write_text(json.dumps(index))
    # A FIFO where a listing should be is refused, not read forever.
    listing.unlink()
    os.mkfifo(listing)
    with pytest.raises(ValueError, match="not a regular file"):
        shards.ShardSamples(out)


def test_knobs_the_cli_refuses_are_refused_and_nothing_panics():
    d = np.ones((4, 6), np.float32)
    for t in [float("nan"), -1.0]:
        with pytest.raises(goat_data.GoatError, match="threshold"):
            goat_data.occlusion(d, d, threshold=t)
        with pytest.raises(goat_data.GoatError, match="threshold"):
            goat_data.bad(d, d, t)
    with pytest.raises(goat_data.GoatError, match="max_disp"):
        goat_data.middlebury_evaldisp(d, d, max_disp=float("nan"))
    huge = np.array([[3.4e38, 1.0, 2.0]], np.float32)
    ol, orr = goat_data.occlusion(huge, np.ones_like(huge), "middlebury", rounding="bilinear")
    assert ol.shape == huge.shape
    img = np.zeros((8, 8, 3), np.uint8)
    aug = {"ops": [{"op": "vertical_offset", "prob": 1, "range": [1e19, 1e19]}]}
    with pytest.raises(goat_data.GoatError, match="range"):
        goat_data.Augment(aug).apply({"left": img, "right": img}, "k")


def console_scripts():
    """Where pip put the package's console scripts: the environment's bin/ (a virtual
    environment, what the wheel test in tools/test.sh uses) or bin/ beside a --target install."""
    for d in (pathlib.Path(goat_data.__file__).resolve().parents[1] / "bin",
              pathlib.Path(sys.prefix) / "bin"):
        if (d / "goat-synth").is_file():
            return d
    if os.environ.get("CI") == "true":
        raise AssertionError("CI=true but the goat-* console scripts are not installed")
    pytest.skip("the goat-* console scripts are not installed beside the package")


TOOLS = ["goat-augment", "goat-eval", "goat-inspect", "goat-manifest", "goat-occgen",
         "goat-shards", "goat-synth", "goat-validate"]


def test_the_console_scripts_are_the_tools(tmp_path):
    """Each console script calls its tool in the extension module: the same help, the same exit
    codes (0 ok, 1 problems, 2 error) and the same output bytes as the binary."""
    scripts = console_scripts()
    assert sorted(goat_data._native.tool_names()) == TOOLS
    for name in TOOLS:
        a = subprocess.run([str(scripts / name), "--help"], capture_output=True)
        b = subprocess.run([str(BIN / name), "--help"], capture_output=True)
        assert (a.returncode, a.stdout) == (0, b.stdout), name
        bad = subprocess.run([str(scripts / name), "--no-such-flag"], capture_output=True)
        assert bad.returncode == 2 and b"--no-such-flag" in bad.stderr, name
    runs = {}
    for kind, d in (("script", scripts), ("binary", BIN)):
        out = tmp_path / kind
        r = subprocess.run([str(d / "goat-synth"), "--out", str(out), "--count", "2", "--width",
                            "96", "--height", "64", "--max-disparity", "20", "--seed", "3",
                            "--quiet"], capture_output=True)
        assert r.returncode == 0, r.stderr
        missing = subprocess.run([str(d / "goat-inspect"), str(out / "nonexistent.pfm")],
                                 capture_output=True)
        assert missing.returncode == 1 and b"nonexistent.pfm" in missing.stderr
        runs[kind] = {str(p.relative_to(out)): p.read_bytes()
                      for p in sorted(out.rglob("*")) if p.is_file() and ".goat-synth" not in p.parts}
    assert runs["script"].keys() == runs["binary"].keys() and len(runs["script"]) > 20
    differ = [k for k in runs["script"] if runs["script"][k] != runs["binary"][k]]
    assert not differ, differ


def test_the_readme_python_example_runs(tmp_path, monkeypatch):
    """The README's "Python in a dozen lines" block, run as written on the demo's layout."""
    readme = (REPO / "README.md").read_text()
    blocks = readme.split("```python\n")
    assert len(blocks) >= 2, "no python block in README.md"
    code = blocks[1].split("```")[0]
    tool("goat-synth", "--out", tmp_path / "demo-out" / "dataset", "--count", 1, "--seed", 7, "--quiet")
    tool("goat-shards", "write", tmp_path / "demo-out" / "dataset", "--out",
         tmp_path / "demo-out" / "shards", "--quiet")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "occ.npy").is_file()

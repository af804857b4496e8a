"""Tests of the Python package on the embedded synthetic sonar, through the CLI binary
for the reference figures: `SONARMATCH_BIN` names it (`.ci/run` sets it)."""

import csv
import json
import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import sonarmatch as sm

BIN = os.environ.get("SONARMATCH_BIN", "sonarmatch")


def run(*args: str) -> None:
    subprocess.run([BIN, *args], check=True, capture_output=True)


@pytest.fixture(scope="module")
def pairs_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sm")
    run("synth", "--out", str(root / "data"), "--frames", "60", "--seed", "3")
    run("pairs", "--data", str(root / "data"), "--split", "d", "--seed", "5", "--out", str(root / "d"))
    return root


def test_read_pairs_gives_arrays_and_provenance(pairs_dir: Path) -> None:
    test = sm.read_pairs(pairs_dir / "d" / "test.pairs")
    n = len(test)
    assert n > 0
    assert test.a.shape == (n, 96, 96) and test.a.dtype == np.uint8
    assert test.b.shape == (n, 96, 96)
    assert test.pairs.shape == (n, 2)
    assert test.labels.dtype == np.bool_ and test.labels.shape == (n,)
    assert set(test.kinds) <= {"obj-obj+", "obj-obj-", "obj-bg-"}
    # The first patch of pair 0 is the patch its index names.
    assert np.array_equal(test.a[0], test.patches[test.pairs[0, 0]])
    info = test.patch_info
    assert len(info) == test.patches.shape[0]
    assert any(i["class"] is None for i in info) and any(i["class"] for i in info)
    assert isinstance(test.meta, dict)


def test_make_pairs_equals_the_command_line(pairs_dir: Path) -> None:
    sets = sm.make_pairs(pairs_dir / "data", split="d", seed=5)
    assert sorted(sets) == ["test", "train", "val"]
    cli = sm.read_pairs(pairs_dir / "d" / "test.pairs")
    assert np.array_equal(sets["test"].pairs, cli.pairs)
    assert np.array_equal(sets["test"].patches, cli.patches)
    assert np.array_equal(sets["test"].labels, cli.labels)


def test_scores_and_evaluation_equal_the_command_lines(pairs_dir: Path) -> None:
    test = sm.read_pairs(pairs_dir / "d" / "test.pairs")
    sift = sm.load("sift")
    assert sift.name == "sift"
    ours = sift.score_batch(test.a, test.b)
    assert ours.dtype == np.float32 and ours.shape == (len(test),)
    out = pairs_dir / "sift.csv"
    run("score", "--model", "sift", "--pairs", str(pairs_dir / "d" / "test.pairs"), "--out", str(out))
    with open(out) as f:
        theirs = np.array([float(r["score"]) for r in csv.DictReader(f)], dtype=np.float32)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
    # One pair at a time gives the batch's score; float32 grey values give the uint8 ones'.
    assert sift.score(test.a[0], test.b[0]) == pytest.approx(float(ours[0]), abs=1e-6)
    as_float = sift.score_batch(test.a[:4].astype(np.float32), test.b[:4].astype(np.float32))
    np.testing.assert_array_equal(as_float, ours[:4])
    # Values a rounding error outside 0-255 still round into range.
    nudged = test.a[:4].astype(np.float32) + np.where(test.a[:4] == 0, -0.2, 0.2).astype(np.float32)
    nudged = np.where(test.a[:4] == 255, 255.3, nudged).astype(np.float32)
    np.testing.assert_array_equal(sift.score_batch(nudged, test.b[:4]), ours[:4])
    with pytest.raises(TypeError):
        sm.load(None)  # type: ignore[arg-type]

    e = sm.evaluate(ours, test.labels, test.kinds, threshold=sift.threshold, name="sift")
    js = pairs_dir / "sift.json"
    run("evaluate", "--scorer", "sift", "--pairs", str(pairs_dir / "d" / "test.pairs"), "--json", str(js))
    cli = json.loads(js.read_text())
    assert e["auc"] == pytest.approx(cli["auc"], abs=1e-12)
    assert e["per_kind"] == pytest.approx(cli["per_kind"], abs=1e-12)
    assert e["fpr95"] == pytest.approx(cli["fpr95"], abs=1e-12)
    # Labels are booleans or 0/1, never strings (bool("False") is True), and agree with kinds.
    with pytest.raises(sm.SonarmatchError, match="labels must be booleans or 0/1"):
        sm.evaluate(ours, ["False"] * len(test), test.kinds)
    flipped = np.array(test.labels, dtype=bool)
    flipped[0] = not flipped[0]
    with pytest.raises(sm.SonarmatchError, match="pair 0 is of kind"):
        sm.evaluate(ours, flipped, test.kinds)


@pytest.fixture(scope="module")
def net_dir(pairs_dir: Path) -> Path:
    d = pairs_dir / "d"
    run_dir = pairs_dir / "net"
    run("train", "--model", "two-chan-score", "--train", str(d / "train.pairs"), "--val", str(d / "val.pairs"),
        "--out", str(run_dir), "--epochs", "1", "--batch", "32")
    return run_dir


def command_line_scores(pairs_dir: Path, spec: str, name: str, *extra: str) -> np.ndarray:
    """`sonarmatch score --model SPEC` of the test pairs, as float32."""
    out = pairs_dir / f"{name}.csv"
    run("score", "--model", spec, "--pairs", str(pairs_dir / "d" / "test.pairs"), "--out", str(out), *extra)
    with open(out) as f:
        return np.array([float(r["score"]) for r in csv.DictReader(f)], dtype=np.float32)


def test_a_trained_network_scores_like_the_command_line(pairs_dir: Path, net_dir: Path) -> None:
    d = pairs_dir / "d"
    run_dir = net_dir
    test = sm.read_pairs(d / "test.pairs")
    net = sm.load(str(run_dir))
    assert net.name == "two-chan-score" and net.threshold == 0.5
    ours = net.score_batch(test.a, test.b)
    theirs = command_line_scores(pairs_dir, str(run_dir), "net")
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)


def test_a_mirrored_network_scores_like_the_command_line(pairs_dir: Path, net_dir: Path) -> None:
    d = pairs_dir / "d"
    test = sm.read_pairs(d / "test.pairs")
    spec = "mirrored:" + str(net_dir)
    net = sm.load(spec)
    assert net.name == "mirrored(two-chan-score)"
    ours = net.score_batch(test.a, test.b)
    # The mean of the plain scores and those of both patches mirrored left to right.
    plain = sm.load(str(net_dir))
    a_m = np.ascontiguousarray(test.a[:, :, ::-1])
    b_m = np.ascontiguousarray(test.b[:, :, ::-1])
    by_hand = (plain.score_batch(test.a, test.b) + plain.score_batch(a_m, b_m)) / 2
    np.testing.assert_allclose(ours, by_hand, rtol=0, atol=1e-6)
    theirs = command_line_scores(pairs_dir, spec, "mirrored")
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)


def test_mc_dropout_is_seeded_and_scores_like_the_command_line(pairs_dir: Path, net_dir: Path) -> None:
    d = pairs_dir / "d"
    test = sm.read_pairs(d / "test.pairs")
    spec = "mc-dropout:" + str(net_dir)
    net = sm.load(spec)
    assert net.name == "mc-dropout(two-chan-score)"
    ours = net.score_batch(test.a, test.b)
    assert ((ours >= 0) & (ours <= 1)).all()
    np.testing.assert_array_equal(ours, sm.load(spec).score_batch(test.a, test.b))
    plain = sm.load(str(net_dir)).score_batch(test.a, test.b)
    assert np.abs(ours - plain).max() > 1e-4, "dropout was not on"
    # The masks restart at each call: the command line hands all pairs in one batch too.
    theirs = command_line_scores(pairs_dir, spec, "mc", "--batch-size", str(len(ours)))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)


def test_scoring_releases_the_gil(pairs_dir: Path) -> None:
    test = sm.read_pairs(pairs_dir / "d" / "test.pairs")
    sift = sm.load("sift")
    ticks = []
    stop = threading.Event()

    def tick() -> None:
        while not stop.is_set():
            ticks.append(1)
            stop.wait(0.001)

    t = threading.Thread(target=tick)
    t.start()
    before = len(ticks)
    sift.score_batch(test.a, test.b)
    during = len(ticks) - before
    stop.set()
    t.join()
    # With the GIL held for the whole batch the other thread could not have run at all.
    assert during > 0


@pytest.mark.parametrize(
    "a, message",
    [
        (np.zeros((2, 64, 64), np.uint8), "shape (N, 96, 96)"),
        (np.zeros((2, 96, 96), np.float32) + 300.0, "grey values 0 to 255"),
        (np.full((2, 96, 96), np.nan, np.float32), "grey values 0 to 255"),
        (np.zeros((2, 96, 96), np.int64), "uint8 or float32"),
        ([[1, 2]], "uint8 or float32"),
    ],
)
def test_bad_patches_are_refused_by_name(a: object, message: str) -> None:
    with pytest.raises(sm.SonarmatchError, match=message.replace("(", r"\(").replace(")", r"\)")):
        sm.load("sift").score_batch(a, np.zeros((2, 96, 96), np.uint8))


def test_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.pairs"
    with pytest.raises(sm.SonarmatchError, match="nope.pairs"):
        sm.read_pairs(missing)
    with pytest.raises(sm.SonarmatchError, match="not-a-run"):
        sm.load(str(tmp_path / "not-a-run"))
    with pytest.raises(sm.SonarmatchError, match="split"):
        sm.make_pairs(tmp_path, split="x")
    assert issubclass(sm.SonarmatchError, ValueError)


# Runs recorded in four views (mirrored, each in both orders): their graphs average four passes.
FOUR_VIEWS = {f"{m}-four-views": m for m in ["two-chan-class", "siamese-class"]}
# A central-surround run: its graph crops the fovea (MatMul) and averages the surround (AveragePool).
CENTRAL_SURROUND = {"two-chan-class-central-surround": "two-chan-class"}
# A run of the five-stage tower: its graph's convolutions are 3x3.
DEEP = {"two-chan-score-five-3x3": "two-chan-score"}


@pytest.mark.parametrize(
    # best and best-descriptor: the presets, whose runs score each pair mirrored as well, and so
    # do their graphs.
    "model", ["two-chan-class", "two-chan-score", "siamese-class", "siamese-score", "siamese-descriptor",
              "best", "best-descriptor", *FOUR_VIEWS, *CENTRAL_SURROUND, *DEEP]
)
def test_onnx_runtime_runs_the_export_to_the_same_scores(
    pairs_dir: Path, net_dir: Path, model: str
) -> None:
    ort = pytest.importorskip("onnxruntime")
    d = pairs_dir / "d"
    run_dir = net_dir
    if model != "two-chan-score":
        run_dir = pairs_dir / model
        views = ["--test-views", "mirrored-both-orders"] if model in FOUR_VIEWS else []
        if model in CENTRAL_SURROUND:
            views = ["--input", "central-surround", "--batch-norm"]
        if model in DEEP:
            views = ["--stages", "five-3x3"]
        network = {**FOUR_VIEWS, **CENTRAL_SURROUND, **DEEP}.get(model, model)
        run("train", "--model", network, *views, "--train", str(d / "val.pairs"),
            "--val", str(d / "val.pairs"), "--out", str(run_dir), "--epochs", "1", "--batch", "32")
    onnx = pairs_dir / f"{model}.onnx"
    run("export", "--model", str(run_dir), "--out", str(onnx), "--force")
    test = sm.read_pairs(d / "test.pairs")
    # 1,000 pairs: the test pairs, then random pairings of their patches.
    rng = np.random.default_rng(0)
    n = 1000
    ia = rng.integers(0, len(test), n)
    ib = rng.integers(0, len(test), n)
    a = test.a[ia]
    b = np.where(rng.random(n)[:, None, None] < 0.5, test.a[ib], test.b[ib])
    ours = sm.load(str(run_dir)).score_batch(a, b)
    options = ort.SessionOptions()
    options.intra_op_num_threads = 2
    session = ort.InferenceSession(str(onnx), options, providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]
    assert names == ["a", "b"]
    assert [o.name for o in session.get_outputs()] == ["match_probability"]
    feed = {"a": a[:, None].astype(np.float32), "b": b[:, None].astype(np.float32)}
    (theirs,) = session.run(None, feed)
    assert theirs.shape == (n, 1)
    np.testing.assert_allclose(theirs[:, 0], ours, rtol=0, atol=1e-5)


def test_export_refuses_what_it_cannot_export(pairs_dir: Path, net_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.onnx"
    for model, message in [("sift", b"not a run directory"), (str(tmp_path), b"config.json")]:
        r = subprocess.run([BIN, "export", "--model", model, "--out", str(out)], capture_output=True)
        assert r.returncode != 0 and message in r.stderr, r.stderr
    out.write_bytes(b"keep")
    r = subprocess.run([BIN, "export", "--model", str(net_dir), "--out", str(out)], capture_output=True)
    assert r.returncode != 0 and b"--force" in r.stderr
    assert out.read_bytes() == b"keep"
    # --force never replaces the run's own files, nor a file that is not a regular one.
    for target, message in [(net_dir / "config.json", b"choose"),
                            (net_dir / "log.csv", b"file of the run directory"),
                            (net_dir / "checkpoint" / "best-001.bpk", b"file of the run directory"),
                            (tmp_path, b"directory")]:
        before = target.read_bytes() if target.is_file() else None
        r = subprocess.run([BIN, "export", "--model", str(net_dir), "--out", str(target), "--force"],
                           capture_output=True)
        assert r.returncode != 0 and message in r.stderr, r.stderr
        if before is not None:
            assert target.read_bytes() == before
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    r = subprocess.run([BIN, "export", "--model", str(net_dir), "--out", str(fifo), "--force"],
                       capture_output=True)
    assert r.returncode != 0 and b"not a regular file" in r.stderr, r.stderr
    assert fifo.is_fifo()
    # A new file inside the run directory is fine.
    r = subprocess.run([BIN, "export", "--model", str(net_dir), "--out", str(net_dir / "model.onnx")],
                       capture_output=True)
    assert r.returncode == 0, r.stderr
    # A run directory whose weights were cut short: the error names the weights file.
    cut = tmp_path / "cut"
    cut.mkdir()
    for f in net_dir.iterdir():
        if f.is_file():
            data = f.read_bytes()
            (cut / f.name).write_bytes(data[: len(data) // 2] if f.name == "model.bpk" else data)
    r = subprocess.run([BIN, "export", "--model", str(cut), "--out", str(tmp_path / "c.onnx")], capture_output=True)
    assert r.returncode != 0 and b"model.bpk" in r.stderr, r.stderr
    assert not (tmp_path / "c.onnx").exists()


def test_descriptors_equal_the_command_lines(pairs_dir: Path, net_dir: Path, tmp_path: Path) -> None:
    d = pairs_dir / "d"
    run_dir = tmp_path / "desc"
    run("train", "--model", "siamese-descriptor", "--train", str(d / "val.pairs"), "--val",
        str(d / "val.pairs"), "--out", str(run_dir), "--epochs", "1", "--batch", "32")
    test = sm.read_pairs(d / "test.pairs")
    for spec, dim in [(str(run_dir), 96), ("mirrored:" + str(run_dir), 96), ("sift-mean", 128)]:
        describer = sm.load_describer(spec)
        assert describer.dim == dim
        ours = describer.embed(test.patches)
        assert ours.shape == (len(test.patches), dim) and ours.dtype == np.float32
        csv_path = tmp_path / "d.csv"
        run("embed", "--model", spec, "--pairs", str(d / "test.pairs"), "--out",
            str(tmp_path / "d.desc"), "--csv", str(csv_path), "--force")
        theirs = np.loadtxt(csv_path, delimiter=",", dtype=np.float32, ndmin=2)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
        norms = np.linalg.norm(ours, axis=1)
        assert np.all((np.abs(norms - 1) < 1e-5) | (norms == 0))
    assert len(sm.load_describer(str(run_dir)).model_id) == 64
    with pytest.raises(sm.SonarmatchError, match="no descriptor of one"):
        sm.load_describer(str(net_dir))

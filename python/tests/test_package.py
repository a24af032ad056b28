"""The Python package against the command lines: the same frame gives the same bits."""

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import depthseg
from conftest import REAL, ROOT, run


def intr_flag(k):
    return ",".join(repr(float(v)) for v in k)


def test_generator_and_samples_file_give_the_cli_samples(samples):
    import h5py

    f = depthseg.SamplesFile(str(samples))
    g = depthseg.Generator("room-people", 11)
    assert len(f) == 3 and f.meta["intrinsics"] == g.meta["intrinsics"]
    with h5py.File(samples, "r") as h:
        for i in range(len(f)):
            a, b = f[i], g.sample(i)
            for key in ("depth", "label", "instance"):
                assert np.array_equal(a[key], b[key]), key
                assert np.array_equal(a[key], h[key][i]), key
            assert a["seed"] == b["seed"] and a["index"] == b["index"] == i
            assert len(a["people"]) == len(b["people"]) == h["people"][i]
            for k, (p, q) in enumerate(zip(a["people"], b["people"])):
                for key in ("joints", "part_centre", "part_axis", "camera_from_body", "pose", "shape"):
                    assert np.array_equal(p[key], q[key]), key
                assert np.array_equal(p["joints"], h["joints"][i, k])
    with pytest.raises(IndexError):
        f[3]
    assert np.array_equal(f[-1]["depth"], f[2]["depth"])


def test_segment_gives_the_labels_of_fcn_predict(bins, frame, tmp_path):
    from PIL import Image

    path, mm, k = frame
    run(bins / "fcn", "predict", "--input", path, "--intrinsics", intr_flag(k), "--out", tmp_path)
    cli = np.asarray(Image.open(tmp_path / "frame.classes.png")).astype(np.uint8)
    out = depthseg.Segmenter().segment(mm, intrinsics=k)
    assert out.labels.dtype == np.uint8 and out.labels.shape == mm.shape
    assert np.array_equal(out.labels, cli)
    assert out.person.sum() > 1000, "the frame's people are found"
    # Millimetres as uint16 or metres as float32: the same frame.
    again = depthseg.Segmenter().segment(mm.astype(np.float32) * np.float32(0.001), intrinsics=k)
    assert np.array_equal(again.labels, cli)


def test_pose_gives_the_people_of_pose_estimate(bins, frame, tmp_path):
    path, mm, k = frame
    for joints in ("mesh", "kinect-sdk"):
        out = tmp_path / f"poses-{joints}.json"
        run(bins / "pose", "estimate", "--input", path, "--intrinsics", intr_flag(k),
            "--joints", joints, "--out", out)
        cli = json.loads(out.read_text())["samples"][0]["people"]
        labels = depthseg.Segmenter().segment(mm, intrinsics=k).labels
        people = depthseg.pose(mm, labels, intrinsics=k, joints=joints)
        assert len(people) >= 1
        # Positions come as tuples, JSON has lists: the same numbers, bit for bit.
        assert json.loads(json.dumps(people)) == cli, joints
        assert {j["name"] for j in people[0]["joints"]} >= {"head", "knee_left"}


def test_a_real_kinect_frame_matches_the_cli(bins, tmp_path):
    from PIL import Image

    frames = REAL / "utd-dev" / "png16"
    assert frames.is_dir(), f"{frames} is missing: the real frames live beside the repository"
    path = sorted(frames.glob("*.png"))[0]
    k = (285.63, 285.63, 159.0, 120.0)
    run(bins / "pose", "estimate", "--input", path, "--intrinsics", intr_flag(k), "--out", tmp_path / "p.json")
    cli = json.loads((tmp_path / "p.json").read_text())["samples"][0]["people"]
    mm = np.asarray(Image.open(path)).astype(np.uint16)
    labels = depthseg.Segmenter().segment(mm, intrinsics=k).labels
    assert json.loads(json.dumps(depthseg.pose(mm, labels, intrinsics=k))) == cli


def test_onnx_export_runs_in_onnxruntime_as_in_candle(bins, frame, tmp_path):
    import onnx
    import onnxruntime as ort

    _, mm, k = frame
    shipped = depthseg.Segmenter()
    run(bins / "fcn", "export", "--onnx", tmp_path / "cli.onnx")
    shipped.export_onnx(tmp_path / "py.onnx")
    assert (tmp_path / "cli.onnx").read_bytes() == (tmp_path / "py.onnx").read_bytes()
    rng = np.random.default_rng(5)
    cases = [("shipped", shipped, shipped.network_input(mm, intrinsics=k))]
    for arch in ("thesis", "skip"):
        x = rng.uniform(-1, 2, (2, 1, 50, 70)).astype(np.float32)
        cases.append((arch, depthseg.Segmenter.untrained(arch, seed=3), x))
    for name, seg, x in cases:
        p = tmp_path / f"{name}.onnx"
        seg.export_onnx(p)
        m = onnx.load(p)
        onnx.checker.check_model(m, full_check=True)
        assert m.opset_import[0].version >= 17
        got = ort.InferenceSession(str(p), providers=["CPUExecutionProvider"]).run(None, {"depth": x})[0]
        want = seg.logits(x)
        assert got.shape == want.shape == (x.shape[0], 13, x.shape[2], x.shape[3])
        assert np.abs(got - want).max() <= 1e-4, name
        top2 = np.sort(want, axis=1)[:, -2:]
        clear = top2[:, 1] - top2[:, 0] > 1e-4  # an untrained network has near-ties
        assert np.array_equal(got.argmax(1)[clear], want.argmax(1)[clear]), name
        if name == "shipped":
            assert clear.all() or np.array_equal(got.argmax(1), want.argmax(1))


def test_bad_input_is_a_value_error_with_the_message():
    seg = depthseg.Segmenter()
    good = np.full((48, 64), 1500, np.uint16)
    cases = [
        (lambda: seg.segment(np.zeros((3, 4, 5), np.uint16), camera="kinect-v1"), "2-D"),
        (lambda: seg.segment(np.zeros((4, 5), np.int32), camera="kinect-v1"), "int32"),
        (lambda: seg.segment([[1, 2]], camera="kinect-v1"), "numpy array"),
        (lambda: seg.segment(good, intrinsics=(float("nan"), 50, 32, 24)), "finite"),
        (lambda: seg.segment(good), "intrinsics"),
        (lambda: seg.segment(good, camera="nosuch"), "nosuch"),
        (lambda: seg.segment(good, intrinsics=(50, 50, 32, 24), camera="kinect-v1"), "not both"),
        (lambda: seg.segment(good, camera="kinect-v1", units_per_metre=0), "units_per_metre"),
        (lambda: depthseg.pose(good, np.zeros((4, 4), np.uint8), camera="kinect-v1"), "labels are"),
        (lambda: depthseg.pose(good, np.full((48, 64), 13, np.uint8), camera="kinect-v1"), "class id 13"),
        (lambda: seg.logits(np.zeros((1, 2, 8, 8), np.float32)), "[N, 1, H, W]"),
        (lambda: depthseg.Generator("nosuch"), "nosuch"),
        (lambda: depthseg.Segmenter.untrained("resnet"), "resnet"),
    ]
    for call, words in cases:
        with pytest.raises(ValueError, match=None) as e:
            call()
        assert words in str(e.value), (words, str(e.value))
    with pytest.raises(FileNotFoundError):
        depthseg.SamplesFile("/nonexistent/x.h5")
    with pytest.raises((OSError, ValueError)):
        depthseg.Segmenter("/nonexistent-model")
    # A frame with no readings, all-NaN, or one pixel: no person, not a crash.
    for depth in (np.zeros((48, 64), np.uint16), np.full((48, 64), np.nan, np.float32)):
        out = seg.segment(depth, camera="kinect-v1")
        assert not out.person.any()
        assert depthseg.pose(depth, out.labels, camera="kinect-v1") == []


def test_calls_release_the_gil(frame):
    _, mm, k = frame
    seg = depthseg.Segmenter()
    seg.segment(mm, intrinsics=k)
    ticks, stop = [0], threading.Event()

    def count():
        while not stop.is_set():
            ticks[0] += 1

    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    for _ in range(3):
        seg.segment(mm, intrinsics=k)
    busy = time.perf_counter() - start
    stop.set()
    t.join()
    # Holding the GIL, the counter could run only between calls (a few switch intervals of
    # 5 ms); released, it runs all along (millions of ticks a second).
    assert ticks[0] > 20_000 * busy * 10, (ticks[0], busy)


def test_the_streaming_dataset_example_runs():
    r = subprocess.run(
        [sys.executable, str(ROOT / "python" / "examples" / "torch_stream.py"), "--set", "2", "--n", "3"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) >= 2 and lines[0].startswith("item 0: depth"), r.stdout
    s = depthseg.SampleStream("2", seed=0, n=3)
    assert len(s) == 3 and [x["index"] for x in s] == [0, 1, 2]


def readme_block(section):
    """The ```python block of README section `section`."""
    text = (ROOT / "README.md").read_text()
    part = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    return part.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_readme_examples_run(bins, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    py = readme_block("From Python")
    assert len(py.strip().splitlines()) <= 5
    r = subprocess.run([sys.executable, "-c", py], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "person pixels" in r.stdout, r.stderr
    run(bins / "fcn", "export", "--onnx", "room-skip.onnx")
    deploy = readme_block("Deploying the model")
    assert len(deploy.strip().splitlines()) <= 5
    r = subprocess.run([sys.executable, "-c", deploy], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "(1, 13, 120, 160)" in r.stdout, r.stderr


def test_a_file_that_crashes_libhdf5_raises_instead_of_killing_python():
    # A mutant of a frames file on which libhdf5 segfaults (tests/fixtures, docs/fuzzing.md).
    with pytest.raises(OSError, match="libhdf5 crashed opening it"):
        depthseg.SamplesFile(str(ROOT / "tests" / "fixtures" / "libhdf5-segfault.h5"))

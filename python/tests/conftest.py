"""Fixtures of the package's tests: the command-line binaries its results are compared with,
and one generated frame with people, as a 16-bit PNG and as arrays."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import depthseg

ROOT = Path(__file__).resolve().parents[2]
# The real frames of the workplace, beside the repository (read, never copied; optional).
REAL = ROOT.parent / "shared" / "real"


@pytest.fixture(scope="module")
def bins() -> Path:
    """The folder of the release binaries (DEPTHSEG_BIN, else target/release)."""
    d = Path(os.environ.get("DEPTHSEG_BIN", ROOT / "target" / "release"))
    missing = [b for b in ("raycast-gen", "fcn", "pose") if not (d / b).exists()]
    if missing:
        pytest.fail(
            f"{d} lacks {', '.join(missing)}: run `cargo build --release --bin raycast-gen "
            "--bin fcn --bin pose` (or set DEPTHSEG_BIN) first"
        )
    return d


def run(*args, **kw):
    """Runs a command line; fails the test with its stderr if it fails."""
    r = subprocess.run([str(a) for a in args], capture_output=True, text=True, **kw)
    assert r.returncode == 0, f"{args[0]} exited {r.returncode}:\n{r.stderr}"
    return r


@pytest.fixture(scope="module")
def samples(bins, tmp_path_factory) -> Path:
    """Three `room-people` samples of seed 11, written by raycast-gen."""
    out = tmp_path_factory.mktemp("samples") / "room-people.h5"
    run(bins / "raycast-gen", "--set", "room-people", "--n", 3, "--seed", 11, "--out", out)
    return out


@pytest.fixture(scope="module")
def frame(samples, tmp_path_factory):
    """A sample with people as a 16-bit PNG in millimetres: (path, uint16 array, intrinsics)."""
    from PIL import Image

    f = depthseg.SamplesFile(str(samples))
    s = next(f[i] for i in range(len(f)) if f[i]["people"])
    mm = np.round(s["depth"] * 1000).astype(np.uint16)
    path = tmp_path_factory.mktemp("frame") / "frame.png"
    Image.fromarray(mm).save(path)
    assert np.array_equal(np.asarray(Image.open(path)), mm)
    return path, mm, f.meta["intrinsics"]

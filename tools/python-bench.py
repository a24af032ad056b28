#!/usr/bin/env python3
"""The Python package's cost over the Rust library, and onnxruntime beside candle, in one run.

    python3 tools/python-bench.py [--runs 30] [--threads 2] [--png FRAME.png --intrinsics fx,fy,cx,cy]

On one 640×480 frame already in memory (a generated `room-people` frame unless --png names
one), alternating blocks of each so that both see the same machine load:
  1. `Segmenter.segment()` called from Python against the same segmentation timed inside Rust
     (`time_library`, no Python in the loop): the package's overhead per frame;
  2. the network alone, one pass on the frame's network input: onnxruntime (CPU execution
     provider, the exported graph) against candle (`Segmenter.logits`).
Prints medians in ms. Needs `pip install . onnxruntime` (the package built in release).
"""

import argparse
import os
import statistics
import tempfile
import time

import numpy as np


def median_ms(xs):
    return 1000 * statistics.median(xs)


def timed(f, runs):
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30, help="timed calls per case and block")
    ap.add_argument("--blocks", type=int, default=3, help="alternating blocks per comparison")
    ap.add_argument("--threads", type=int, default=2, help="RAYON_NUM_THREADS and onnxruntime's intra-op threads")
    ap.add_argument("--png", help="a 16-bit depth PNG (millimetres) instead of a generated frame")
    ap.add_argument("--intrinsics", help="fx,fy,cx,cy of --png")
    a = ap.parse_args()
    # Before the package starts its thread pools.
    os.environ.setdefault("RAYON_NUM_THREADS", str(a.threads))
    import depthseg
    import onnxruntime as ort

    if a.png:
        from PIL import Image

        depth = np.asarray(Image.open(a.png)).astype(np.uint16)
        k = tuple(float(v) for v in a.intrinsics.split(","))
        what = a.png
    else:
        g = depthseg.Generator("room-people", 1)
        s = next(s for s in (g.sample(i) for i in range(10)) if s["people"])
        depth, k = s["depth"], g.meta["intrinsics"]
        what = f"room-people seed 1 sample {s['index']}"
    h, w = depth.shape
    print(f"frame: {what}, {w}×{h}; {a.threads} threads; {a.blocks} blocks of {a.runs} calls each")

    for mirror in (True, False):
        seg = depthseg.Segmenter(mirror=mirror)
        seg.segment(depth, intrinsics=k)  # warm up
        py, rust = [], []
        for _ in range(a.blocks):
            py += timed(lambda: seg.segment(depth, intrinsics=k), a.runs)
            rust += seg.time_library(depth, a.runs, intrinsics=k)
        p, r = median_ms(py), median_ms(rust)
        print(
            f"segment, mirror {'on ' if mirror else 'off'}: Python call {p:7.2f} ms, Rust library {r:7.2f} ms, "
            f"overhead {100 * (p - r) / r:+.1f} %"
        )

    seg = depthseg.Segmenter()
    x = seg.network_input(depth, intrinsics=k)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "shipped.onnx")
        seg.export_onnx(path)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = a.threads
        opts.inter_op_num_threads = 1
        sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
        sess.run(None, {"depth": x})
        seg.logits(x)
        o, c = [], []
        for _ in range(a.blocks):
            o += timed(lambda: sess.run(None, {"depth": x}), a.runs)
            c += timed(lambda: seg.logits(x), a.runs)
        diff = float(np.abs(sess.run(None, {"depth": x})[0] - seg.logits(x)).max())
    print(
        f"network, one pass on {x.shape[3]}×{x.shape[2]}: onnxruntime {ort.__version__} {median_ms(o):7.2f} ms, "
        f"candle {median_ms(c):7.2f} ms (max |Δ| of the logits {diff:.1e})"
    )


if __name__ == "__main__":
    main()

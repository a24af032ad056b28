#!/usr/bin/env python3
"""The PyTorch side of `fcn bench`: the same two networks, batches, optimiser and cases, on the CPU.

`fcn bench` cannot call PyTorch, so it compares with the figures this script printed, kept in
crates/fcn/baselines/pytorch-cpu.toml (dated, with the machine and versions). Re-measure on your
own machine, alternating with `fcn bench`, before quoting a ratio:

    python3 -m venv venv && venv/bin/pip install torch numpy
    venv/bin/python tools/pytorch-bench.py --threads 2 > pytorch-cpu.toml

Each case mirrors crates/fcn/src/bench.rs: a synthetic batch (a near box per image on
background, labelled by quadrant), one untimed warm-up, then `--runs` timed runs of
3 SGD steps (160×120, batch 8) or 1 step (640×480, batch 2); inference is batch 1, forward plus
argmax to the host. The optimiser is fcn's `Optimiser::thesis()` at lr 0.01 (SGD, momentum 0.5,
dampening 0.5, weight decay 1e-4), the loss class-weighted softmax cross-entropy (weights 1).
Peak RSS is the process's high-water mark during the case (reset before it through
/proc/self/clear_refs), as `fcn bench` reports its own.
"""
import argparse
import os
import platform
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

NUM_CLASSES = 13
STAGES = [32, 64, 128, 256]


class Encoder(nn.Module):
    """Pairs of 3×3 conv + ReLU, each pair followed by a 2×2 max pool (thesis Figure 4.1)."""

    def __init__(self):
        super().__init__()
        c_in, layers = 1, []
        for c in STAGES:
            layers.append(nn.ModuleList([nn.Conv2d(c_in, c, 3, padding=1), nn.Conv2d(c, c, 3, padding=1)]))
            c_in = c
        self.stages = nn.ModuleList(layers)

    def forward(self, x):
        out = []
        for a, b in self.stages:
            x = F.max_pool2d(F.relu(b(F.relu(a(x)))), 2)
            out.append(x)
        return out


def upsample(c_in, c_out, s):
    """An s× transposed convolution: kernel 2s, stride s, padding s/2 (fcn's Deconv::upsample)."""
    return nn.ConvTranspose2d(c_in, c_out, 2 * s, stride=s, padding=s // 2)


class Thesis(nn.Module):
    def __init__(self):
        super().__init__()
        self.enc = Encoder()
        self.score = nn.Conv2d(STAGES[3], NUM_CLASSES, 1)
        self.up = upsample(NUM_CLASSES, NUM_CLASSES, 16)

    def forward(self, x):
        return self.up(self.score(self.enc(x)[3]))


class Skip(nn.Module):
    def __init__(self):
        super().__init__()
        n = NUM_CLASSES
        self.enc = Encoder()
        self.score16 = nn.Conv2d(STAGES[3], n, 1)
        self.score8 = nn.Conv2d(STAGES[2], n, 1)
        self.score4 = nn.Conv2d(STAGES[1], n, 1)
        self.up16 = upsample(n, n, 2)
        self.up8 = upsample(n, n, 2)
        self.up4 = upsample(n, n, 4)

    def forward(self, x):
        f = self.enc(x)
        s8 = self.up16(self.score16(f[3])) + self.score8(f[2])
        s4 = self.up8(s8) + self.score4(f[1])
        return self.up4(s4)


class Padded(nn.Module):
    """fcn's Model::forward: zero-pad (background) to multiples of 16, run, crop back."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        h, w = x.shape[2], x.shape[3]
        x = F.pad(x, (0, -w % 16, 0, -h % 16))
        return self.net(x)[:, :, :h, :w]


def synthetic_batch(n, w, h):
    x = torch.zeros(n, 1, h, w)
    y = torch.zeros(n, h, w, dtype=torch.long)
    for b in range(n):
        for r in range(h // 4, 3 * h // 4):
            xs = torch.arange(w // 4 + b % 3, 3 * w // 4)
            x[b, 0, r, xs] = 1.2 + 0.001 * xs.float()
            y[b, r, xs] = 1 + ((2 * r // h) * 2 + 2 * xs // w) % 12
    return x, y


def reset_peak():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def peak_rss_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def train_speed(net, batch, w, h, steps, runs):
    torch.manual_seed(0)
    model = Padded(net())
    opt = torch.optim.SGD(model.parameters(), lr=0.01, momentum=0.5, dampening=0.5, weight_decay=1e-4)
    x, y = synthetic_batch(batch, w, h)
    weight = torch.ones(NUM_CLASSES)

    def step():
        opt.zero_grad(set_to_none=True)
        loss = F.cross_entropy(model(x), y, weight=weight)
        loss.backward()
        opt.step()
        return loss.item()

    reset_peak()
    step()
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        for _ in range(steps):
            step()
        out.append(steps * batch / (time.perf_counter() - t))
    return out, peak_rss_mb()


def infer_speed(net, w, h, runs):
    torch.manual_seed(0)
    model = Padded(net()).eval()
    x, _ = synthetic_batch(1, w, h)
    reset_peak()
    with torch.no_grad():
        model(x).argmax(1).numpy()
        out = []
        for _ in range(runs):
            t = time.perf_counter()
            model(x).argmax(1).numpy()
            out.append((time.perf_counter() - t) * 1e3)
    return out, peak_rss_mb()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--threads", type=int, default=2, help="torch.set_num_threads (fcn bench uses every core)")
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="skip the slow 640×480 training case")
    p.add_argument("--machine", default=f"{os.cpu_count()}-core {platform.machine()}", help="where it ran, for the table")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    nets = {"thesis": Thesis, "skip": Skip}
    print(f'# tools/pytorch-bench.py --threads {a.threads} --runs {a.runs}')
    print(f'machine = "{a.machine}"')
    print(f'measured = "{time.strftime("%Y-%m-%d")}"')
    print(f'torch = "{torch.__version__}"')
    print(f'threads = {a.threads}')
    print(f'mkldnn = {str(torch.backends.mkldnn.is_available()).lower()}')
    for name, net in nets.items():
        cases = [("train", 8, 160, 120, lambda: train_speed(net, 8, 160, 120, 3, a.runs))]
        if not a.quick:
            cases.append(("train", 2, 640, 480, lambda: train_speed(net, 2, 640, 480, 1, a.runs)))
        cases.append(("infer", 1, 160, 120, lambda: infer_speed(net, 160, 120, max(a.runs, 5))))
        cases.append(("infer", 1, 640, 480, lambda: infer_speed(net, 640, 480, a.runs)))
        for what, batch, w, h, run in cases:
            runs, rss = run()
            unit = "images/s" if what == "train" else "ms per image"
            print()
            print("[[case]]")
            print(f'arch = "{name}"\nwhat = "{what}"\nbatch = {batch}\nwidth = {w}\nheight = {h}')
            print(f"median = {statistics.median(runs):.3f}  # {unit}")
            print(f"runs = [{', '.join(f'{r:.3f}' for r in runs)}]")
            print(f"peak_rss_mb = {rss:.1f}")
            sys.stdout.flush()


if __name__ == "__main__":
    main()

"""Stream generated training samples into PyTorch: depth in, body-part labels out.

    python python/examples/torch_stream.py --set room --seed 1 --n 4

Each worker of a DataLoader draws its own share of the indices; sample i is always sample i
of `raycast-gen --set SET --seed SEED`, so the stream is the same with any number of workers.
Without PyTorch installed the dataset still iterates (the loop below runs without a loader).
"""

import argparse

import numpy as np

import depthseg

try:
    import torch
    from torch.utils.data import DataLoader, IterableDataset, get_worker_info
except ImportError:  # the example runs without PyTorch, one sample at a time
    torch = None
    IterableDataset = object

    def get_worker_info():
        return None


class GeneratedDepth(IterableDataset):
    """(depth float32 [1, H, W] metres, labels int64 [H, W]) pairs drawn on the fly."""

    def __init__(self, set="room", seed=0, n=1000):
        self.set, self.seed, self.n = set, seed, n

    def __iter__(self):
        info = get_worker_info()
        workers, me = (1, 0) if info is None else (info.num_workers, info.id)
        stream = depthseg.SampleStream(self.set, self.seed, self.n)
        for i in range(me, self.n, workers):
            s = stream[i]
            depth, labels = s["depth"][None].astype(np.float32), s["label"].astype(np.int64)
            yield (torch.from_numpy(depth), torch.from_numpy(labels)) if torch else (depth, labels)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", default="room")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n", type=int, default=4)
    a = ap.parse_args()
    data = GeneratedDepth(a.set, a.seed, a.n)
    batches = DataLoader(data, batch_size=2) if torch else data
    for k, (depth, labels) in enumerate(batches):
        people = float((labels > 0).float().mean()) if torch else float((labels > 0).mean())
        print(f"item {k}: depth {tuple(depth.shape)}, labels {tuple(labels.shape)}, person pixels {people:.1%}")


if __name__ == "__main__":
    main()

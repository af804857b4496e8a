"""Descriptors a second: sonarmatch's descriptor network (through the Python package,
`load_describer(run).embed`) against the same branch in PyTorch (eager, no_grad), on the
same patches, batch 128, the same thread count, alternating runs in one process.

Usage: descriptors_vs_pytorch.py RUN_DIR PAIRS_FILE THREADS OUT.json
"""

import json
import os
import sys
import time

import numpy as np
import torch
from torch import nn

import sonarmatch as sm

sys.path.insert(0, os.path.dirname(__file__))
from bench_pytorch import hidden, tower  # noqa: E402  the same layers as the networks bench

BATCH = 128
ROUNDS = 5


def torch_branch() -> nn.Module:
    """The siamese branch with the descriptor network's head: linear, L2-normalised."""
    body = nn.Sequential(tower(1, [16, 32, 64, 32]), hidden(128, 96), nn.Linear(96, 96))
    return body.eval()


def main() -> None:
    run, pairs, threads, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    torch.set_num_threads(threads)
    patches = sm.read_pairs(pairs).patches
    x = torch.from_numpy(patches.astype(np.float32)[:, None] / 255.0)
    ours = sm.load_describer(run)
    net = torch_branch()

    def run_ours() -> None:
        ours.embed(patches)

    def run_torch() -> None:
        with torch.no_grad():
            for i in range(0, len(x), BATCH):
                nn.functional.normalize(net(x[i : i + BATCH]), dim=1)

    run_ours()
    run_torch()
    times = {"sonarmatch": [], "pytorch": []}
    for _ in range(ROUNDS):
        for name, f in [("sonarmatch", run_ours), ("pytorch", run_torch)]:
            t = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - t)
    result = {
        "patches": len(patches),
        "threads": threads,
        "batch": BATCH,
        "torch": torch.__version__,
        "load_before": open("/proc/loadavg").read().split()[:3],
    }
    for name, ts in times.items():
        best = min(ts)
        result[name] = {"descriptors_per_s": len(patches) / best, "seconds": ts}
    result["ratio"] = result["sonarmatch"]["descriptors_per_s"] / result["pytorch"]["descriptors_per_s"]
    with open(out + ".tmp", "w") as f:
        json.dump(result, f, indent=2)
    os.replace(out + ".tmp", out)
    print(
        f"{len(patches)} patches, {threads} threads: sonarmatch "
        f"{result['sonarmatch']['descriptors_per_s']:.0f}/s, PyTorch "
        f"{result['pytorch']['descriptors_per_s']:.0f}/s, ratio {result['ratio']:.2f}x"
    )


if __name__ == "__main__":
    main()

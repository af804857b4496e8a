"""The four sonarmatch networks in PyTorch, timed exactly as sonarmatch's
`bench_nets` example times them: one training step (forward, backward, Adam) at batch 128,
inference at batch 128, latency at batch 1, on uniform random 96x96 patches.

Usage: bench_pytorch.py OUT.json THREADS
"""

import json
import sys
import time

import torch
from torch import nn

BATCH = 128
WARMUP = 2
STEPS = 6
# Inference batches and batch-1 runs: more than training steps, since each is shorter
# (the same counts as bench_nets.rs).
INFER_STEPS = 20
LATENCY_RUNS = 200
SIZE = 96
LR = 1e-3
EPS = 1e-8  # sonarmatch's ADAM_EPSILON (PyTorch's default)


def tower(channels_in, filters):
    """Valid 5x5 conv + ReLU + 2x2 max-pool per stage, then flatten."""
    layers, c = [], channels_in
    for f in filters:
        layers += [nn.Conv2d(c, f, 5), nn.ReLU(), nn.MaxPool2d(2)]
        c = f
    return nn.Sequential(*layers, nn.Flatten())


def hidden(i, o):
    return nn.Sequential(nn.Linear(i, o), nn.ReLU(), nn.Dropout(0.5))


class TwoChannel(nn.Module):
    def __init__(self, outputs):
        super().__init__()
        self.body = nn.Sequential(
            tower(2, [16, 32, 32, 16]), hidden(64, 64), hidden(64, 32), nn.Linear(32, outputs)
        )

    def forward(self, a, b):
        return self.body(torch.cat([a, b], 1))


class Siamese(nn.Module):
    def __init__(self, outputs):
        super().__init__()
        self.branch = nn.Sequential(
            tower(1, [16, 32, 64, 32]), hidden(128, 96), nn.Linear(96, 96), nn.Sigmoid()
        )
        self.decision = nn.Sequential(hidden(192, 64), nn.Linear(64, outputs))

    def forward(self, a, b):
        n = a.shape[0]
        f = self.branch(torch.cat([a, b], 0))
        return self.decision(torch.cat([f[:n], f[n:]], 1))


NETWORKS = {
    "two-chan-class": lambda: (TwoChannel(2), "class"),
    "two-chan-score": lambda: (TwoChannel(1), "score"),
    "siamese-class": lambda: (Siamese(2), "class"),
    "siamese-score": lambda: (Siamese(1), "score"),
}


def bench(name):
    torch.manual_seed(1)
    model, head = NETWORKS[name]()
    optim = torch.optim.Adam(model.parameters(), lr=LR, eps=EPS)
    a = torch.rand(BATCH, 1, SIZE, SIZE)
    b = torch.rand(BATCH, 1, SIZE, SIZE)
    labels = torch.arange(BATCH) % 2
    loss_fn = nn.CrossEntropyLoss() if head == "class" else nn.BCEWithLogitsLoss()
    target = labels if head == "class" else labels.float().unsqueeze(1)

    def step():
        optim.zero_grad()
        loss = loss_fn(model(a, b), target)
        loss.backward()
        optim.step()
        loss.item()

    model.train()
    for _ in range(WARMUP):
        step()
    t = time.perf_counter()
    for _ in range(STEPS):
        step()
    train = BATCH * STEPS / (time.perf_counter() - t)

    model.eval()
    with torch.no_grad():
        for _ in range(WARMUP):
            model(a, b)
        t = time.perf_counter()
        for _ in range(INFER_STEPS):
            model(a, b)
        infer = BATCH * INFER_STEPS / (time.perf_counter() - t)
        a1, b1 = a[:1].clone(), b[:1].clone()
        for _ in range(WARMUP * 5):
            model(a1, b1)
        t = time.perf_counter()
        for _ in range(LATENCY_RUNS):
            model(a1, b1)
        latency = (time.perf_counter() - t) * 1e3 / LATENCY_RUNS
    print(
        f"{name:>15} (pytorch {torch.__version__}): train {train:7.1f} pairs/s, "
        f"infer {infer:7.1f} pairs/s, latency {latency:6.2f} ms",
        file=sys.stderr,
    )
    return {"train_pairs_s": train, "infer_pairs_s": infer, "latency_b1_ms": latency,
            "backend": f"pytorch {torch.__version__} eager"}


def main():
    out, threads = sys.argv[1], int(sys.argv[2])
    torch.set_num_threads(threads)
    torch.set_num_interop_threads(1)
    results = {name: bench(name) for name in NETWORKS}
    with open(out + ".tmp", "w") as f:
        json.dump(results, f, indent=2)
    import os
    os.replace(out + ".tmp", out)


if __name__ == "__main__":
    main()

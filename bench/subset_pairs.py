"""Writes a pair file holding a seeded random N of another's pairs (all its patches kept), so
that sonarmatch and scikit-learn can train their kernel machines on exactly the same rows:
with a subset at least as large as the file, neither side draws one of its own.

Usage: subset_pairs.py IN.pairs OUT.pairs N SEED      (bench/.venv: numpy, safetensors)
"""

import sys

import numpy as np
from safetensors import safe_open
from safetensors.numpy import save_file


def main():
    src, dst, n, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    with safe_open(src, "np") as f:
        meta = f.metadata()
        t = {k: f.get_tensor(k) for k in f.keys()}
    if n > len(t["labels"]):
        sys.exit(f"{src}: asked for {n} pairs, the file has {len(t['labels'])}")
    keep = np.sort(np.random.default_rng(seed).permutation(len(t["labels"]))[:n])
    out = {"patches": t["patches"]}
    for k in ("pairs", "labels", "kinds"):
        out[k] = np.ascontiguousarray(t[k][keep])
    save_file(out, dst, metadata=meta)


if __name__ == "__main__":
    main()

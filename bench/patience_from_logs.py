#!/usr/bin/env python3
"""What `train --patience N` would have kept, read from committed five-epoch runs.

Training is deterministic and an epoch's weights depend only on the epochs before it, so a
run stopped by a patience keeps exactly the epoch this finds in the full run's validation
line (the best validation AUC among the epochs it would have trained). Reads the committed
report's step records (docs/results/watertank/steps/*.json) and every five-epoch log.csv
under bench/results/. Usage: python3 bench/patience_from_logs.py [PATIENCE ...] (default 1 2)
"""
import csv, glob, json, os, sys

root = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
EPOCHS = 5


def runs():
    for f in sorted(glob.glob(os.path.join(root, "docs/results/watertank/steps/*.json"))):
        d = json.load(open(f))
        h = ((d.get("details") or {}).get("summary") or {}).get("history")
        if h and len(h) == EPOCHS:
            yield "report " + d["step"], [e["val_auc"] for e in h]
    for f in sorted(glob.glob(os.path.join(root, "bench/results/**/*.csv"), recursive=True)):
        with open(f) as fh:
            rows = list(csv.DictReader(fh))
        if len(rows) == EPOCHS and rows and "val_auc" in rows[0]:
            yield os.path.relpath(f, root), [float(r["val_auc"]) for r in rows]


def with_patience(val, patience):
    """(kept epoch, epochs trained), 1-based, as training.rs stops: after an epoch that is
    `patience` epochs past the best so far; ties keep the earlier epoch."""
    best = 0
    for i, v in enumerate(val):
        if v > val[best]:
            best = i
        if i - best >= patience:
            return best + 1, i + 1
    return best + 1, len(val)


patiences = [int(p) for p in sys.argv[1:]] or [1, 2]
all_runs = list(runs())
print(f"{len(all_runs)} five-epoch runs")
for p in patiences:
    changed = stopped = 0
    for name, val in all_runs:
        full, _ = with_patience(val, EPOCHS)
        kept, trained = with_patience(val, p)
        changed += kept != full
        stopped += trained < EPOCHS
        if kept != full or trained < EPOCHS:
            print(f"  patience {p}: {name}: keeps epoch {kept} (all five: {full}), trains {trained}")
    print(f"patience {p}: the same epoch kept in {len(all_runs) - changed} of {len(all_runs)}, {stopped} stopped early")

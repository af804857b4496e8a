#!/usr/bin/env python3
"""What `train --patience N` would have kept, read from committed five-epoch runs.

Training is deterministic and an epoch's weights depend only on the epochs before it, so a
run stopped by a patience keeps exactly the epoch this finds in the full run's validation
line (the best validation AUC among the epochs it would have trained). Reads every committed
five-epoch run: `reproduce` step records and `train` summaries (*.json under docs/results
and bench/results), log.csv files and training logs' epoch lines under bench/results. Usage: python3 bench/patience_from_logs.py [PATIENCE ...] (default 1 2)
"""
import csv, glob, json, os, sys

root = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
EPOCHS = 5


def step_history(d):
    """The epoch list of a `reproduce` step record or a `train` summary, if any."""
    if not isinstance(d, dict):
        return None
    details = d.get("details")
    summary = details.get("summary") if isinstance(details, dict) else d.get("summary")
    h = summary.get("history") if isinstance(summary, dict) else None
    return h if isinstance(h, list) else None


def log_epochs(path):
    """The validation AUCs of a training log's `epoch k/5: ... AUC x | ...` lines, one
    list a run (a log may hold several runs, each starting again at epoch 1)."""
    runs, cur = [], []
    for line in open(path, errors="replace"):
        if line.startswith("epoch ") and "AUC " in line and "/" in line.split()[1]:
            k = int(line.split()[1].split("/")[0])
            if k == 1 and cur:
                runs.append(cur)
                cur = []
            cur.append(float(line.split("AUC ")[1].split()[0]))
    if cur:
        runs.append(cur)
    return runs


def runs():
    """Every committed five-epoch run once (a run copied to several places, or both in a
    record and a log, is counted once: by its validation line to four digits)."""
    seen = set()
    found = []
    for f in sorted(glob.glob(os.path.join(root, "docs/results/**/*.json"), recursive=True)
                    + glob.glob(os.path.join(root, "bench/results/**/*.json"), recursive=True)):
        try:
            h = step_history(json.load(open(f)))
        except (ValueError, UnicodeDecodeError):
            continue
        if h and len(h) == EPOCHS and all("val_auc" in e for e in h):
            found.append((os.path.relpath(f, root), [e["val_auc"] for e in h]))
    for f in sorted(glob.glob(os.path.join(root, "bench/results/**/*.csv"), recursive=True)):
        with open(f) as fh:
            rows = list(csv.DictReader(fh))
        if len(rows) == EPOCHS and rows and "val_auc" in rows[0]:
            found.append((os.path.relpath(f, root), [float(r["val_auc"]) for r in rows]))
    for f in sorted(glob.glob(os.path.join(root, "bench/results/**/*.log"), recursive=True)):
        for val in log_epochs(f):
            if len(val) == EPOCHS:
                found.append((os.path.relpath(f, root), val))
    for name, val in found:
        key = tuple(round(v, 4) for v in val)
        if key not in seen:
            seen.add(key)
            yield name, val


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

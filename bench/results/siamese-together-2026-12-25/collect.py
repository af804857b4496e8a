#!/usr/bin/env python3
"""Collects the siamese classifiers' together-vs-apart runs (run.sh) with the ones that
existed into one JSON: per run D and S AUC, the validation AUC of each epoch, the kept epoch,
whether the run began on the plateau (validation AUC under 0.8 after its first epoch), and
its training time. Usage: collect.py WORK_DIR OUT.json"""
import csv, json, os, statistics, sys

work, out = sys.argv[1], sys.argv[2]
here = os.path.dirname(os.path.abspath(__file__))
res = os.path.normpath(os.path.join(here, ".."))
root = os.path.normpath(os.path.join(res, "..", ".."))
PLATEAU = 0.8


def auc(path):
    return json.load(open(path))["auc"]


def epochs_csv(path):
    return [{"epoch": int(r["epoch"]), "val_auc": float(r["val_auc"]),
             "seconds": float(r["seconds"]), "pairs_per_s": float(r["train_pairs_per_s"])}
            for r in csv.DictReader(open(path))]


def epochs_log(path):
    # "epoch 1/5: ... AUC 0.7337 | 176 s" lines of a training log
    rows = []
    for line in open(path):
        if line.startswith("epoch ") and "AUC" in line:
            e = int(line.split()[1].split("/")[0])
            a = float(line.split("AUC ")[1].split()[0])
            s = float(line.rsplit("|", 1)[1].split()[0])
            rows.append({"epoch": e, "val_auc": a, "seconds": s})
    return rows


def epochs_history(step):
    return [{"epoch": h["epoch"], "val_auc": h["val_auc"], "seconds": h["seconds"],
             "pairs_per_s": h["train_pairs_per_s"]} for h in step["details"]["summary"]["history"]]


runs = []
def add(net, batching, seed, d, s, epochs, source):
    kept = max(epochs, key=lambda e: e["val_auc"])["epoch"]
    runs.append({"network": net, "swap_batching": batching, "seed": seed, "d_auc": d, "s_auc": s,
                 "epochs": epochs, "kept_epoch": kept,
                 "began_on_plateau": epochs[0]["val_auc"] < PLATEAU, "source": source})

steps = os.path.join(root, "docs/results/watertank/steps")
for net in ["siamese-class", "siamese-score"]:
    st = json.load(open(os.path.join(steps, net + ".json")))
    add(net, "apart", 42, st["d"]["auc"], st["s"]["auc"], epochs_history(st),
        "the committed report (docs/results/watertank/steps)")
views = json.load(open(os.path.join(root, "docs/results/watertank/siamese-class-init-views.json")))
for r in views["runs"]:
    if r["init"] == "default" and r["seed"] in (43, 44):
        ep = epochs_csv(os.path.join(res, "siamese-class-init-2026-12-24/logs/sc-default-%d.log.csv" % r["seed"]))
        add("siamese-class", "apart", r["seed"], r["plain"]["d"]["auc"], r["plain"]["s"]["auc"], ep,
            "bench/results/siamese-class-init-2026-12-24 (sc-default)")
old = os.path.join(res, "watertank-siamese-together-2026-12-23")
both = json.load(open(os.path.join(old, "results.json")))
# training.log holds both steps' epoch lines: siamese-class's before "[3/3] siamese-score".
log = open(os.path.join(old, "training.log")).read().split("[3/3] siamese-score")
tmp = os.path.join(work, "_part.log")
open(tmp, "w").write(log[0]); ep_sc = epochs_log(tmp)
open(tmp, "w").write(log[1]); ep_ss = epochs_log(tmp); os.remove(tmp)
add("siamese-class", "siamese-together", 42, both["d"]["siamese-class"]["auc"], both["s"]["siamese-class"]["auc"], ep_sc,
    "bench/results/watertank-siamese-together-2026-12-23")
add("siamese-score", "siamese-together", 42, both["d"]["siamese-score"]["auc"], both["s"]["siamese-score"]["auc"], ep_ss,
    "bench/results/watertank-siamese-together-2026-12-23")
for b, name in [("apart", "apart"), ("siamese-together", "siamese-together")]:
    f = os.path.join(old, "siamese-score-seed43-%s" % name)
    add("siamese-score", b, 43, auc(f + ".d.json"), auc(f + ".s.json"), epochs_log(f + ".log"),
        "bench/results/watertank-siamese-together-2026-12-23")
for net, b, name, seed in [("siamese-score", "siamese-together", "sst-tog", 44), ("siamese-class", "siamese-together", "sct-tog", 43),
                           ("siamese-class", "siamese-together", "sct-tog", 44), ("siamese-score", "apart", "sst-apart", 44)]:
    f = os.path.join(work, "%s-%d" % (name, seed))
    add(net, b, seed, auc(f + ".d.json"), auc(f + ".s.json"), epochs_csv(os.path.join(f, "log.csv")),
        "this study (bench/results/siamese-together-2026-12-25, logs/)")

summary = {}
for net in ["siamese-class", "siamese-score"]:
    for b in ["apart", "siamese-together"]:
        rs = sorted([r for r in runs if r["network"] == net and r["swap_batching"] == b], key=lambda r: r["seed"])
        d = [r["d_auc"] for r in rs]; s = [r["s_auc"] for r in rs]
        summary["%s %s" % (net, b)] = {"seeds": [r["seed"] for r in rs], "d": [round(x, 4) for x in d],
            "d_mean": round(statistics.mean(d), 4), "d_sd": round(statistics.stdev(d), 4),
            "s_mean": round(statistics.mean(s), 4), "s_sd": round(statistics.stdev(s), 4),
            "began_on_plateau": sum(r["began_on_plateau"] for r in rs)}
json.dump({"what": "siamese-class and siamese-score at the paper's budget (5 epochs, batch 128, Adam 1e-3, dropout 0.5, burn's default weights), "
           "each pair's swapped copy in another batch (apart, the default) or in the pair's own (siamese-together), on the committed report's pairs; "
           "evaluations with bootstrap seed 42; began_on_plateau: validation AUC under %.1f after the first epoch" % PLATEAU,
           "commands": ["bench/results/siamese-together-2026-12-25/run.sh PAIRS WORK BINARY",
                        "python3 bench/results/siamese-together-2026-12-25/collect.py WORK OUT.json"],
           "hosts": "this study's four runs: AMD EPYC family 26 model 2 (Zen 5), kernel 7.3.0, 2 cores, 2026-12-25, beside builds and tests at times; "
                    "the others: AMD EPYC Zen 3 (2026-12-23/24) and the committed report's host",
           "summary": summary, "runs": runs}, open(out, "w"), indent=1)
for k, v in summary.items():
    print(k, v)

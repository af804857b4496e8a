"""Gathers the runs of run.sh (in /work/sx) into results.json and training.log here."""
import glob, json, os, sys

here = os.path.dirname(os.path.abspath(__file__))
runs, log = {}, []
for variant in sys.argv[1:]:
    for seed in [42, 1, 2, 3, 4]:
        name = f"{variant}-{seed}"
        path = f"/work/sx/{name}/report/results.json"
        if not os.path.exists(path):
            continue
        d = json.load(open(path))["d"]
        runs[name] = {
            net: {k: m[k] for k in ["auc", "auc_ci", "accuracy", "per_kind", "per_kind_pairs"]}
            for net, m in d.items()
            if isinstance(m, dict) and "per_kind" in m
        }
        log.append(f"== {name}")
        log += [l.rstrip() for l in open(f"/work/sx/{name}.log")
                if l.startswith(("epoch ", "siamese-", "two-chan-")) and ("epoch" in l or "training on" in l)]
json.dump(runs, open(os.path.join(here, "results.json"), "w"), indent=1, sort_keys=True)
open(os.path.join(here, "training.log"), "w").write("\n".join(log) + "\n")
print(len(runs), "runs")

"""The siamese classifiers' test AUC and lowest per-kind accuracy on split D, by variant
and demo seed, from results.json here (made by run.sh; see BENCHMARKS.md)."""
import collections, json, os, sys

# Another result folder of the same layout (../zen3-2026-12-23-recipes) as the argument.
here = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
runs = json.load(open(os.path.join(here, "results.json")))
rows = collections.defaultdict(dict)
for name, nets in runs.items():
    variant, seed = name.rsplit("-", 1)
    for net, m in nets.items():
        rows[(variant, net)][seed] = (m["auc"], min(m["per_kind"].values()))
for (variant, net), by in sorted(rows.items()):
    aucs = [a for a, _ in by.values()]
    mean = sum(aucs) / len(aucs)
    sd = (sum((a - mean) ** 2 for a in aucs) / max(1, len(aucs) - 1)) ** 0.5
    cells = " ".join(f"{s}:{a:.3f}/{k:.3f}" for s, (a, k) in sorted(by.items(), key=lambda x: int(x[0])))
    print(f"{variant:7} {net:14} n={len(by)} mean {mean:.3f} sd {sd:.3f} | {cells}")

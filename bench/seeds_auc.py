#!/usr/bin/env python3
"""AUC of `sonarmatch score` CSVs, each alone and of their mean score (an ensemble).

Usage: bench/seeds_auc.py SCORES.csv [SCORES.csv ...]   (the same pairs in the same order)
This is how docs/results/watertank/seeds.json's test AUCs and ensembles were computed.
"""
import csv
import sys


def load(path):
    rows = list(csv.DictReader(open(path)))
    return [int(r["label"]) for r in rows], [float(r["score"]) for r in rows]


def auc(labels, scores):
    """Mann-Whitney AUC, ties counted half."""
    ranked = sorted(zip(scores, labels))
    ranks, i = [0.0] * len(ranked), 0
    while i < len(ranked):
        j = i
        while j + 1 < len(ranked) and ranked[j + 1][0] == ranked[i][0]:
            j += 1
        for k in range(i, j + 1):
            ranks[k] = (i + j) / 2 + 1
        i = j + 1
    pos = sum(labels)
    rank_sum = sum(r for r, (_, l) in zip(ranks, ranked) if l == 1)
    return (rank_sum - pos * (pos + 1) / 2) / (pos * (len(labels) - pos))


runs = [load(p) for p in sys.argv[1:]]
labels = runs[0][0]
assert all(r[0] == labels for r in runs), "the CSVs must score the same pairs in the same order"
for path, (_, scores) in zip(sys.argv[1:], runs):
    print(f"{auc(labels, scores):.4f}  {path}")
mean = [sum(s) / len(s) for s in zip(*(r[1] for r in runs))]
print(f"{auc(labels, mean):.4f}  mean score of all {len(runs)}")

#!/usr/bin/env bash
# The figures of run.sh: docs/results/watertank/siamese-diff-product.json (the concatenation's
# runs, apart and together, are in docs/results/watertank/siamese-together-3-seeds.json).
# Usage: collect.sh WORK_DIR (from the repository root)
set -eu
python3 bench/collect_runs.py "$1" docs/results/watertank/siamese-diff-product.json \
  "AMD EPYC family 26 model 2 (Zen 5, AVX-512), 2 cores, kernel 7.3.0" \
  --recipe siamese_score_diff_product_together=sst-dp:42,43,44 \
  --recipe siamese_class_diff_product_together=sct-dp:42,43,44 \
  --recipe siamese_class_diff_product_best_schedule=sct-dp-best:42,43,44

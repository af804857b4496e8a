#!/usr/bin/env bash
# The figures of run.sh: docs/results/watertank/best-two-epochs.json.
# Usage: collect.sh WORK_DIR (from the repository root)
set -eu
python3 bench/collect_runs.py "$1" docs/results/watertank/best-two-epochs.json \
  "AMD EPYC family 26 model 2 (Zen 5, AVX-512), 2 cores, kernel 7.3.0" \
  --recipe best=bnk:7,8,9 --recipe best_2_epochs=bnk-2ep:7,8,9

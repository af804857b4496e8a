#!/usr/bin/env bash
# The figures of run.sh: docs/results/watertank/speckle-2026-12-25.json.
# Usage: collect.sh WORK_DIR (from the repository root)
set -eu
python3 bench/collect_runs.py "$1" docs/results/watertank/speckle-2026-12-25.json \
  "AMD EPYC family 26 model 2 (Zen 5, AVX-512), 2 cores, kernel 7.3.0" \
  --recipe best=bnk:7,8,9 --recipe best_speckle=bnk-speckle:7,8,9 \
  --recipe best_descriptor=bdesc-d0:7,8,9 --recipe best_descriptor_speckle=bdesc-speckle:7,8,9,42,43,44

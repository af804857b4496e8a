#!/usr/bin/env bash
# The figures of run.sh: docs/results/watertank/ablations-2026-12-25.json.
# Usage: collect.sh WORK_DIR (from the repository root)
set -eu
python3 bench/collect_runs.py "$1" docs/results/watertank/ablations-2026-12-25.json \
  "AMD EPYC family 26 model 2 (Zen 5, AVX-512), 2 cores, kernel 7.3.0" \
  --recipe best=bnk:7,8,9 --recipe best_central_surround=bcs:7,8,9 \
  --recipe best_dropout_0.25=bnk-d25:7,8,9 \
  --recipe best_descriptor_dropout_0.25=bdesc-d25:7,8,9,42,43,44 \
  --recipe best_descriptor_dropout_0=bdesc-d0:7,8,9 \
  --recipe best_hard_negative_1.5=bnk-hn15:7,8,9 --recipe best_shift_gain=bnk-sg:7,8,9 \
  --recipe best_descriptor_dropout_0_batch_norm=bdesc0-bn:7,8,9 \
  --ensemble ens-best789 --ensemble ens-best789-cs789 --ensemble ens-best789-d25-789 \
  --ensemble ens-best4244-d25-4244

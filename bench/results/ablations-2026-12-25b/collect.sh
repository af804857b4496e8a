#!/usr/bin/env bash
# The figures of run.sh: docs/results/watertank/ablations-2026-12-25b.json.
# Usage: collect.sh WORK_DIR (from the repository root)
set -eu
python3 bench/collect_runs.py "$1" docs/results/watertank/ablations-2026-12-25b.json \
  "AMD EPYC family 26 model 2 (Zen 5, AVX-512), 2 cores, kernel 7.3.0" \
  --recipe best=bnk:7,8,9 --recipe best_descriptor=bdesc-d0:7,8,9 \
  --recipe best_descriptor_no_swap=bdesc-ns:7,8,9,42,43,44 \
  --recipe best_descriptor_no_swap_2_epochs=bdesc-ns2:7,8,9,42,43,44 \
  --recipe best_hinge=bnk-hinge:7,8,9 --recipe best_five_3x3=bnk-deep:7,8,9 \
  --recipe siamese_score_1_epoch=ss1-bce:7,8,9 --recipe siamese_score_1_epoch_hinge=ss1-hinge:7,8,9 \
  --ensemble ens-best789-d0-789 --ensemble ens-best789-ns789 --ensemble ens-best9-desc6

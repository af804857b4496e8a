#!/usr/bin/env bash
# Issue 13 section 2 and issue 17: the siamese classifiers at the paper's budget (5 epochs,
# batch 128, dropout 0.5, burn's default weights) with each pair's swapped copy in its own
# batch (`--swap-batching siamese-together`: each patch through the branch once for both
# orders) against apart (the paper budget's default), on the committed report's pairs.
# The runs that existed already: siamese-class apart 42 (the committed report), 43, 44
# (bench/results/siamese-class-init-2026-12-24, `sc-default-*`); siamese-class together 42,
# siamese-score apart 42 (the report), 43 and together 42, 43
# (bench/results/watertank-siamese-together-2026-12-23). This script trains the rest.
# Usage: run.sh PAIRS_DIR WORK_DIR BINARY   (binary of commit e951443's tree)
set -eu
P=$1; W=$2; SM=$3
T="$(cd "$(dirname "$0")/../.." && pwd)/train-seeds.sh"
"$T" "$P" "$W" sst-tog "$SM" "44" --model siamese-score --swap-batching siamese-together
"$T" "$P" "$W" sct-tog "$SM" "43 44" --model siamese-class --swap-batching siamese-together
"$T" "$P" "$W" sst-apart "$SM" "44" --model siamese-score

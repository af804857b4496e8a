#!/usr/bin/env bash
# The batch-normalised preset after batch normalisation got a kernel of its own (commit
# aad9375), on the committed report's pairs, seeds 7-12 (the seeds of the rows it is paired
# with in docs/results/ablations.md), then two variants over seeds 7-9: the preset at
# width 2, and with horizontal flips; and the six seeds as one ensemble.
# Usage: run.sh PAIRS_DIR WORK_DIR BINARY_AAD9375 BINARY_NEW
# BINARY_AAD9375 trains `--model best-two-chan --batch-norm`, BINARY_NEW (a later commit,
# the same arithmetic) `--model best`, the same recipe under its new name. Each recipe goes
# through bench/train-seeds.sh (resumable; progress in WORK_DIR/progress.log).
set -eu
P=$1; W=$2; OLD=$3; NEW=$4
here=$(cd "$(dirname "$0")/../.." && pwd)
"$here/train-seeds.sh" "$P" "$W" bnk "$OLD" "7 8 9 10 11 12" --model best-two-chan --batch-norm
"$here/ensemble.sh" "$P" "$W/best-six" "$NEW" "$W"/bnk-{7,8,9,10,11,12}
"$here/train-seeds.sh" "$P" "$W" bnk-w2 "$NEW" "7 8 9" --model best --width 2
"$here/train-seeds.sh" "$P" "$W" bnk-flip "$NEW" "7 8 9" --model best --augment-flip

#!/usr/bin/env bash
# Issue 13 section 4, longer schedules with batch normalisation: `--model best --epochs 2`
# (the cosine decay and the weight average then span both epochs, the statistics
# recomputed after each), seeds 7-9, the committed report's pairs; paired with `--model
# best` seeds 7-9 (bnk-7..9 of bench/results/bn-kernel-2026-12-25). Binary: commit
# 009df81's tree.
# Usage: run.sh PAIRS_DIR WORK_DIR BINARY
set -eu
P=$1; W=$2; SM=$3
T="$(cd "$(dirname "$0")/../.." && pwd)/train-seeds.sh"
"$T" "$P" "$W" bnk-2ep "$SM" "7 8 9" --model best --epochs 2

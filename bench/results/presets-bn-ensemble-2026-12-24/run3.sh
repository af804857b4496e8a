#!/usr/bin/env bash
# For the binaries of its date (before 2026-12-25): their `--model best` is today's
# `--model best-descriptor`, their `--model best-two-chan` today's `--model two-chan-class
# --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored`.
# After run2.sh: batch normalisation, its statistics recomputed, in the other preset,
# `--model best` (the descriptor network) with --batch-norm --norm-statistics recomputed,
# seeds 7-9, paired with run.sh's `best` runs of the same seeds (stopped for time after
# seed 7: 1,034 s a run).
set -u
P=${1:-/work/pairs}; W=${2:-/work/w2}; SM=${3:-target/release/sonarmatch}
bench/train-seeds.sh "$P" "$W" best-bn-rc "$SM" "7 8 9" --model best --batch-norm --norm-statistics recomputed || exit 1
echo "$(date -u +%T) run3 all done" >> "$W/progress.log"

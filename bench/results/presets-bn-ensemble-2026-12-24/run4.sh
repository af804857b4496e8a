#!/usr/bin/env bash
# For the binaries of its date (before 2026-12-25): their `--model best` is today's
# `--model best-descriptor`, their `--model best-two-chan` today's `--model two-chan-class
# --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored`.
# After run3.sh, as time allowed: one probe of the recomputed recipe over two epochs (the
# cosine decay then spans both), seed 7, the recomputed runs' worst seed: a lead, not a row.
set -u
P=${1:-/work/pairs}; W=${2:-/work/w2}; SM=${3:-target/release/sonarmatch}
bench/train-seeds.sh "$P" "$W" best-two-chan-bn-rc-2ep "$SM" "7" --model best-two-chan --batch-norm --norm-statistics recomputed --epochs 2 || exit 1
echo "$(date -u +%T) run4 all done" >> "$W/progress.log"

#!/usr/bin/env bash
# For the binaries of its date (before 2026-12-25): their `--model best` is today's
# `--model best-descriptor`, their `--model best-two-chan` today's `--model two-chan-class
# --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored`.
# After run.sh: the batch-normalised best-two-chan again, seeds 7-12, with its running
# statistics recomputed for the averaged weights after the epoch (`--norm-statistics
# recomputed`: the same training steps as best-two-chan-bn's, other statistics), alone and
# as one ensemble, and with the `best` preset's six runs.
set -u
P=${1:-/work/pairs}; W=${2:-/work/w2}; SM=${3:-target/release/sonarmatch}
E=$W/ensembles
runs() { local name=$1; shift; for s in "$@"; do printf '%s ' "$W/$name-$s"; done; }
bench/train-seeds.sh "$P" "$W" best-two-chan-bn-rc "$SM" "7 8 9 10 11 12" --model best-two-chan --batch-norm --norm-statistics recomputed || exit 1
bench/ensemble.sh "$P" "$E/bn-rc-six" "$SM" $(runs best-two-chan-bn-rc 7 8 9 10 11 12) || exit 1
bench/ensemble.sh "$P" "$E/presets-bn-rc-twelve" "$SM" $(runs best 7 8 9 10 11 12) $(runs best-two-chan-bn-rc 7 8 9 10 11 12) || exit 1
echo "$(date -u +%T) run2 all done" >> "$W/progress.log"

#!/usr/bin/env bash
# For the binaries of its date (before 2026-12-25): their `--model best` is today's
# `--model best-descriptor`, their `--model best-two-chan` today's `--model two-chan-class
# --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored`.
# Batch normalisation in the presets' ensemble (issue 13, section 4), on the committed
# report's pairs (`sonarmatch pairs --split d|s --seed 42`), on an AMD EPYC Zen 5:
# the six batch-normalised best-two-chan runs of seeds 7-12 (bench/results/
# two-chan-width-bn-2026-12-24, already trained in WORK) as one ensemble; the `best` preset
# (the descriptor network) over seeds 7-12 again on this CPU (the Zen 3's runs are gone with
# that machine) and the plain best-two-chan's seeds 9-12 (7 and 8 are in WORK), so that the
# twelve-member ensembles of both presets are computed side by side: best + best-two-chan
# against best + best-two-chan --batch-norm.
set -u
P=${1:-/work/pairs}; W=${2:-/work/w2}; SM=${3:-target/release/sonarmatch}
E=$W/ensembles
runs() { local name=$1; shift; for s in "$@"; do printf '%s ' "$W/$name-$s"; done; }
bench/ensemble.sh "$P" "$E/bn-six" "$SM" $(runs best-two-chan-bn 7 8 9 10 11 12) || exit 1
bench/train-seeds.sh "$P" "$W" best "$SM" "7 8 9 10 11 12" --model best || exit 1
bench/train-seeds.sh "$P" "$W" best-two-chan-w1 "$SM" "9 10 11 12" --model best-two-chan || exit 1
bench/ensemble.sh "$P" "$E/best-six" "$SM" $(runs best 7 8 9 10 11 12) || exit 1
bench/ensemble.sh "$P" "$E/two-chan-six" "$SM" $(runs best-two-chan-w1 7 8 9 10 11 12) || exit 1
bench/ensemble.sh "$P" "$E/presets-twelve" "$SM" $(runs best 7 8 9 10 11 12) $(runs best-two-chan-w1 7 8 9 10 11 12) || exit 1
bench/ensemble.sh "$P" "$E/presets-bn-twelve" "$SM" $(runs best 7 8 9 10 11 12) $(runs best-two-chan-bn 7 8 9 10 11 12) || exit 1
echo "$(date -u +%T) all done" >> "$W/progress.log"

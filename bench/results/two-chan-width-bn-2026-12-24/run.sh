#!/usr/bin/env bash
# best-two-chan widened (--width 2) and batch-normalised (--batch-norm), against the preset
# itself, on the committed report's pairs (`sonarmatch pairs --split d|s --seed 42`), on an
# AMD EPYC Zen 5; then best-two-chan over two epochs, seeds 10-12 (seeds 7-9 are
# bench/results/best-two-chan-2ep-2026-12-24's, on a Zen 3, whose arithmetic this CPU's
# reproduces: seeds 7 and 8 of the preset below), and the normalised runs' seeds 10-12
# (the queue of this session, in this order).
set -u
P=${1:-/work/pairs}; W=${2:-/work/w2}; SM=${3:-target/release/sonarmatch}
bench/train-seeds.sh "$P" "$W" best-two-chan-w2 "$SM" "7 8 9 10 11 12" --model best-two-chan --width 2
# The preset itself, seeds 7 and 8 (identical, to the printed digit, to the AMD EPYC Zen 3
# runs of docs/results/watertank/two-chan-one-epoch.json, whose seeds 7-12 are the baseline)
bench/train-seeds.sh "$P" "$W" best-two-chan-w1 "$SM" "7 8" --model best-two-chan
bench/train-seeds.sh "$P" "$W" best-two-chan-bn "$SM" "7 8 9" --model best-two-chan --batch-norm
bench/train-seeds.sh "$P" "$W" best-two-chan-2ep "$SM" "10 11 12" --model best-two-chan --epochs 2
bench/train-seeds.sh "$P" "$W" best-two-chan-bn "$SM" "10 11 12" --model best-two-chan --batch-norm

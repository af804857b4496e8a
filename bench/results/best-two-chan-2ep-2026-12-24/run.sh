#!/usr/bin/env bash
# For the binaries of its date (before 2026-12-25): their `--model best` is today's
# `--model best-descriptor`, their `--model best-two-chan` today's `--model two-chan-class
# --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored`.
# best-two-chan over two epochs (cosine decay over both), seeds 7-9, on the committed pairs:
bench/train-seeds.sh /work/rep-1223/work/pairs /work/t6 best-two-chan-2ep SONARMATCH "7 8 9" --model best-two-chan --epochs 2
python3 bench/results/preset-hard-negative-2026-12-24/collect.py /work/t6 /work/ts docs/results/watertank/two-chan-two-epochs.json best-two-chan-2ep two-chan-1ep 7 8 9

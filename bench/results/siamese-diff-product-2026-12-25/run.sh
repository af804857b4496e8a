#!/usr/bin/env bash
# Issue 13 section 2: the siamese classifiers at the paper's budget (5 epochs, batch 128,
# dropout 0.5, burn's default weights) with `--pair-features diff-product` (fc1 reads
# [|fa - fb|, fa * fb], the same in either order) and each pair's swapped copy in its own
# batch (`--swap-batching siamese-together`: for these features the copy is the same input
# again, so each batch holds 64 pairs twice, at the paper's 678 steps an epoch and each
# patch through the branch once), seeds 42-44, the committed report's pairs. Paired with
# the concatenation, apart and together, of bench/results/siamese-together-2026-12-25
# (docs/results/watertank/siamese-together-3-seeds.json). Binary: commit beeeacd's tree.
# Usage: run.sh PAIRS_DIR WORK_DIR BINARY
set -eu
P=$1; W=$2; SM=$3
T="$(cd "$(dirname "$0")/../.." && pwd)/train-seeds.sh"
"$T" "$P" "$W" sst-dp "$SM" "42 43 44" --model siamese-score --pair-features diff-product --swap-batching siamese-together
"$T" "$P" "$W" sct-dp "$SM" "42 43 44" --model siamese-class --pair-features diff-product --swap-batching siamese-together
# And siamese-class with diff-product on `best`'s schedule (one epoch, cosine decay, weight
# average 0.998, batch normalisation with recomputed statistics, scored mirrored).
"$T" "$P" "$W" sct-dp-best "$SM" "42 43 44" --model siamese-class --pair-features diff-product --batch-norm --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored --swap-batching siamese-together

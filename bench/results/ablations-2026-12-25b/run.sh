#!/usr/bin/env bash
# Session 2026-12-25 (second)'s ablations on the committed report's pairs, paired with
# `--model best`'s seeds 7-9 (bnk-7..9 of bench/results/bn-kernel-2026-12-25) and
# `--model best-descriptor`'s seeds 7-9 (bdesc-d0-7..9 of bench/results/ablations-2026-12-25)
# and 42-44 (the committed report's step record): best-descriptor without swapped pairs
# (one epoch: half the steps; two epochs: as many steps as with them), the hinge loss on
# best and on siamese-score at the presets' schedule (with He weights against siamese-score's
# own plateau, as the demo trains it), and the five-stage 3x3 tower on best; then the
# ensembles. Binaries: commit 95c2f41's (`--no-swap`) for the descriptor rows, 417c89e's
# (`--loss`) for the hinge rows and the ensembles, 3b281cf's for `--stages` (before the review's fixes, which change no arithmetic).
# Usage: run.sh PAIRS_DIR WORK_DIR BINARY
set -eu
P=$1; W=$2; SM=$3
here=$(cd "$(dirname "$0")/../.." && pwd)
T="$here/train-seeds.sh"
"$T" "$P" "$W" bdesc-ns "$SM" "7 8 9" --model best-descriptor --no-swap
"$T" "$P" "$W" bdesc-ns2 "$SM" "7 8 9" --model best-descriptor --no-swap --epochs 2
"$T" "$P" "$W" bdesc-ns "$SM" "42 43 44" --model best-descriptor --no-swap
"$T" "$P" "$W" bnk-hinge "$SM" "7 8 9" --model best --loss hinge
SCHED="--epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored --init siamese-he"
# shellcheck disable=SC2086
"$T" "$P" "$W" ss1-bce "$SM" "7 8 9" --model siamese-score $SCHED
# shellcheck disable=SC2086
"$T" "$P" "$W" ss1-hinge "$SM" "7 8 9" --model siamese-score $SCHED --loss hinge
"$here/ensemble.sh" "$P" "$W/ens-best789-d0-789" "$SM" "$W"/bnk-{7,8,9} "$W"/bdesc-d0-{7,8,9}
"$here/ensemble.sh" "$P" "$W/ens-best789-ns789" "$SM" "$W"/bnk-{7,8,9} "$W"/bdesc-ns-{7,8,9}
"$T" "$P" "$W" bnk-deep "$SM" "7 8 9" --model best --stages five-3x3
"$T" "$P" "$W" bdesc-ns2 "$SM" "42 43 44" --model best-descriptor --no-swap --epochs 2
# All fifteen runs of the two preset recipes (the committed report's runs in R,
# docs/results/watertank/work/runs; bnk-10..12 of bench/results/bn-kernel-2026-12-25):
#   ensemble.sh P W/ens-best9-desc6 SM W/bnk-{7..12} R/best.seed4{2,3,4} W/bdesc-d0-{7,8,9} R/best-descriptor.seed4{2,3,4}
# One draw of the descriptor network without swapped pairs at the paper's budget (BENCHMARKS.md,
# "What the whole reproduction takes on the Zen 5"):
"$T" "$P" "$W" sdesc-ns "$SM" "42" --model siamese-descriptor --no-swap

#!/usr/bin/env bash
# Issue 13 section 4, speckle jitter: `--augment-speckle 0.2` (each training pixel times its
# own factor, uniform with mean 1 and standard deviation 0.2) on both presets, seeds 7-9,
# the committed report's pairs; paired with `--model best` seeds 7-9 (bnk-7..9 of
# bench/results/bn-kernel-2026-12-25) and `--model best-descriptor` seeds 7-9 (bdesc-d0-7..9
# of bench/results/ablations-2026-12-25). Binary: commit 45644ec's tree (its speckle
# arithmetic is 0b3bd47's; only the config.json spelling of no speckle changed).
# Usage: run.sh PAIRS_DIR WORK_DIR BINARY
set -eu
P=$1; W=$2; SM=$3
T="$(cd "$(dirname "$0")/../.." && pwd)/train-seeds.sh"
"$T" "$P" "$W" bnk-speckle "$SM" "7 8 9" --model best --augment-speckle 0.2
"$T" "$P" "$W" bdesc-speckle "$SM" "7 8 9 42 43 44" --model best-descriptor --augment-speckle 0.2

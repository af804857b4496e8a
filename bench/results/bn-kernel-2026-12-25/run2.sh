#!/usr/bin/env bash
# After run.sh: the preset's schedule with batch normalisation on two-chan-score (a third
# network for the ensembles), seeds 7-9, and ensembles of the runs at hand: the preset's
# nine (seeds 7-12 here and the committed report's 42-44), and those nine with the
# report's three best-descriptor runs.
# Usage: run2.sh PAIRS_DIR WORK_DIR BINARY REPORT_DIR (REPORT_DIR/work/runs: the report's runs)
set -eu
P=$1; W=$2; SM=$3; R=$4
here=$(cd "$(dirname "$0")/../.." && pwd)
"$here/train-seeds.sh" "$P" "$W" bnk-score "$SM" "7 8 9" --model two-chan-score --batch-norm \
  --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored
nine=("$W"/bnk-{7,8,9,10,11,12} "$R"/work/runs/best.seed{42,43,44})
"$here/ensemble.sh" "$P" "$W/best-nine" "$SM" "${nine[@]}"
"$here/ensemble.sh" "$P" "$W/best-nine-descriptor-three" "$SM" "${nine[@]}" \
  "$R"/work/runs/best-descriptor.seed{42,43,44}
"$here/ensemble.sh" "$P" "$W/best-six-score-three" "$SM" "$W"/bnk-{7,8,9,10,11,12} "$W"/bnk-score-{7,8,9}

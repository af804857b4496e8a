#!/usr/bin/env bash
# Session 2026-12-25's ablations on the committed report's pairs, paired with `--model
# best`'s seeds 7-9 (bnk-7..9 of bench/results/bn-kernel-2026-12-25, the same arithmetic)
# and `--model best-descriptor`'s as it was then (seeds 7-9 on this Zen 5 and the committed
# report's 42-44, docs/results/ablations.md): the central-surround two-stream input and
# dropout 0.25, obj-obj- weight 1.5, shift and gain on best; dropout 0.25 (seeds 7-9,
# 42-44) and 0 (seeds 7-9), and batch normalisation without dropout, on best-descriptor;
# then the ensembles. Binary: commit 0084795's (`--input`); seed 7 of
# bdesc-d25 was trained by commit aad9375's binary under `--model best --dropout 0.25`, when
# `best` was the descriptor recipe (the descriptor's arithmetic is unchanged since), and its
# marker rewritten to the flags below. Since commit 594f41a `best-descriptor` itself has
# dropout 0, so the last recipe below is `--model best-descriptor` from then on.
# Usage: run.sh PAIRS_DIR WORK_DIR BINARY REPORT_RUNS (REPORT_RUNS: docs/results/watertank/work/runs)
set -eu
P=$1; W=$2; SM=$3; R=$4
here=$(cd "$(dirname "$0")/../.." && pwd)
"$here/train-seeds.sh" "$P" "$W" bcs "$SM" "7 8 9" --model best --input central-surround
"$here/train-seeds.sh" "$P" "$W" bdesc-d25 "$SM" "7 8 9" --model best-descriptor --dropout 0.25
"$here/train-seeds.sh" "$P" "$W" bnk-d25 "$SM" "7 8 9" --model best --dropout 0.25
"$here/train-seeds.sh" "$P" "$W" bdesc-d25 "$SM" "42 43 44" --model best-descriptor --dropout 0.25
"$here/train-seeds.sh" "$P" "$W" bdesc-d0 "$SM" "7 8 9" --model best-descriptor --dropout 0
# With commit 594f41a's binary (best-descriptor without dropout):
"$here/train-seeds.sh" "$P" "$W" bdesc0-bn "$SM" "7 8 9" --model best-descriptor --batch-norm
"$here/train-seeds.sh" "$P" "$W" bnk-hn15 "$SM" "7 8 9" --model best --hard-negative-weight 1.5
"$here/train-seeds.sh" "$P" "$W" bnk-sg "$SM" "7 8 9" --model best --augment-shift 4 --augment-gain 0.2
"$here/ensemble.sh" "$P" "$W/ens-best789" "$SM" "$W"/bnk-{7,8,9}
"$here/ensemble.sh" "$P" "$W/ens-best789-cs789" "$SM" "$W"/bnk-{7,8,9} "$W"/bcs-{7,8,9}
"$here/ensemble.sh" "$P" "$W/ens-best789-d25-789" "$SM" "$W"/bnk-{7,8,9} "$W"/bdesc-d25-{7,8,9}
"$here/ensemble.sh" "$P" "$W/ens-best4244-d25-4244" "$SM" "$R"/best.seed4{2,3,4} "$W"/bdesc-d25-4{2,3,4}
# By class: the three best runs' ensemble on D (docs/results/watertank/by-class-best-7-9.json).
"$SM" evaluate --scorer "ensemble:$W/bnk-7,$W/bnk-8,$W/bnk-9" --pairs "$P/d/test.pairs" \
  --by-class --seed 42 --json "$W/ens-best789-byclass.d.json"
# (committed without its ROC points: a few lines of Python dropped every "roc" key)

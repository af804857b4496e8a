#!/usr/bin/env bash
# For the binaries of its date (before 2026-12-25): their `--model best` is today's
# `--model best-descriptor`, their `--model best-two-chan` today's `--model two-chan-class
# --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored`.
# Issue 13 section 4: cosine learning-rate decay (`train --lr-schedule cosine`) on the best
# recipe (`--model best`: siamese-descriptor, 1 epoch, weight average 0.998, scored
# mirrored), against the same recipe at a constant rate (the preset until this study; the
# preset decays since, so "best" names the constant rate explicitly), same seeds and pairs (the committed report's, seed
# 42), one after another on this CPU; then three epochs with decay, the test pairs watched
# (logged every epoch, never used for selection). Resumable: a finished run is skipped, a cut
# one resumed. Usage: run.sh PAIRS_DIR WORK_DIR SONARMATCH_BINARY [RECIPE:SEED ...]
set -u
P=$1; W=$2; SM=$3; shift 3
SPECS=("$@")
[ ${#SPECS[@]} -gt 0 ] || SPECS=(best:7 cosine:7 best:8 cosine:8 best:9 cosine:9 cosine3:7 cosine3:8 cosine3:9)
export SONARMATCH_NO_PROGRESS=1
mkdir -p "$W"
for spec in "${SPECS[@]}"; do
  recipe=${spec%%:*}; seed=${spec##*:}
  case $recipe in
    best) extra=(--lr-schedule constant) ;;
    cosine) extra=(--lr-schedule cosine) ;;
    cosine3) extra=(--lr-schedule cosine --epochs 3 --watch "$P/d/test.pairs") ;;
  esac
  out=$W/$recipe-$seed
  # model.bpk is written after every epoch, so only the marker says a run has ended.
  if [ ! -f "$out.trained" ]; then
    resume=(); [ -d "$out" ] && resume=(--resume)
    echo "$(date -u +%T) train $spec ${resume[*]}" >> "$W/progress.log"
    "$SM" train --model best --seed "$seed" "${extra[@]}" --train "$P/d/train.pairs" \
      --val "$P/d/val.pairs" --out "$out" "${resume[@]}" >> "$out.log" 2>&1 \
      || { echo "train failed $spec" >> "$W/progress.log"; exit 1; }
    touch "$out.trained"
  fi
  for s in d s; do
    [ -f "$out.$s.json" ] || "$SM" evaluate --scorer "$out" --pairs "$P/$s/test.pairs" \
      --seed 42 --json "$out.$s.json" >> "$out.log" 2>&1 \
      || { echo "evaluate failed $spec $s" >> "$W/progress.log"; exit 1; }
  done
  echo "$(date -u +%T) done $spec" >> "$W/progress.log"
done
echo "$(date -u +%T) all done" >> "$W/progress.log"

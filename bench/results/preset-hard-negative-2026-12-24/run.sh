#!/usr/bin/env bash
# Issue 13 section 4, hard-negative mining: the best preset (`train --model best`:
# siamese-descriptor, 1 epoch, cosine decay, weight average 0.998, scored mirrored) with
# each obj-obj- training pair (two objects of different classes) weighing 1.5 in the loss
# (`--hard-negative-weight 1.5`), seeds 7-9, on the committed report's pairs (seed 42).
# Paired with the preset's own seeds 7-9 of bench/results/lr-cosine-2026-12-24 (same CPU,
# same kernels: nothing under crates/sonarmatch-nets changed the arithmetic since 0ad2b34).
# Resumable: a finished run is skipped, a cut one resumed.
# Usage: run.sh PAIRS_DIR WORK_DIR SONARMATCH_BINARY [SEED ...]
set -u
P=$1; W=$2; SM=$3; shift 3
SEEDS=("$@"); [ ${#SEEDS[@]} -gt 0 ] || SEEDS=(7 8 9)
export SONARMATCH_NO_PROGRESS=1
mkdir -p "$W"
for seed in "${SEEDS[@]}"; do
  out=$W/hn15-$seed
  # model.bpk is written after every epoch, so only the marker says a run has ended.
  if [ ! -f "$out.trained" ]; then
    resume=(); [ -d "$out" ] && resume=(--resume)
    echo "$(date -u +%T) train $seed ${resume[*]}" >> "$W/progress.log"
    "$SM" train --model best --hard-negative-weight 1.5 --seed "$seed" \
      --train "$P/d/train.pairs" --val "$P/d/val.pairs" --out "$out" "${resume[@]}" \
      >> "$out.log" 2>&1 || { echo "train failed $seed" >> "$W/progress.log"; exit 1; }
    touch "$out.trained"
  fi
  for s in d s; do
    [ -f "$out.$s.json" ] || "$SM" evaluate --scorer "$out" --pairs "$P/$s/test.pairs" \
      --seed 42 --json "$out.$s.json" >> "$out.log" 2>&1 \
      || { echo "evaluate failed $seed $s" >> "$W/progress.log"; exit 1; }
  done
  echo "$(date -u +%T) done $seed" >> "$W/progress.log"
done
members=$(printf "$W/hn15-%s," "${SEEDS[@]}"); members=${members%,}
for s in d s; do
  [ -f "$W/ensemble.$s.json" ] || "$SM" evaluate --scorer "ensemble:$members" \
    --pairs "$P/$s/test.pairs" --seed 42 --json "$W/ensemble.$s.json" >> "$W/ensembles.log" 2>&1
done
echo "$(date -u +%T) all done" >> "$W/progress.log"

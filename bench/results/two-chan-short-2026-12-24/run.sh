#!/usr/bin/env bash
# Issue 13 section 4: the best preset's schedule on the other strong network. Watched runs
# of two-chan-class (bench/results/lr-cosine-two-chan-2026-12-24) peaked on D in epoch 1 or
# 2 of 5 while validation kept a later one; this trains two-chan-class for ONE epoch with
# the preset's settings (cosine decay, weight average 0.998, scored mirrored), seeds 7-12,
# on the committed report's pairs (seed 42), then the six as one ensemble and, with the six
# `--model best` descriptor runs of bench/results/lr-cosine-2026-12-24, twelve members of two
# architectures. Resumable: a finished run is skipped, a cut one resumed.
# Usage: run.sh PAIRS_DIR WORK_DIR DESCRIPTOR_WORK_DIR SONARMATCH_BINARY [SEED ...]
set -u
P=$1; W=$2; DW=$3; SM=$4; shift 4
SEEDS=("$@"); [ ${#SEEDS[@]} -gt 0 ] || SEEDS=(7 8 9 10 11 12)
export SONARMATCH_NO_PROGRESS=1
mkdir -p "$W"
for seed in "${SEEDS[@]}"; do
  out=$W/two-chan-1ep-$seed
  # model.bpk is written after every epoch, so only the marker says a run has ended.
  if [ ! -f "$out.trained" ]; then
    resume=(); [ -d "$out" ] && resume=(--resume)
    echo "$(date -u +%T) train $seed ${resume[*]}" >> "$W/progress.log"
    "$SM" train --model two-chan-class --epochs 1 --lr-schedule cosine --weight-average 0.998 \
      --test-views mirrored --seed "$seed" --train "$P/d/train.pairs" --val "$P/d/val.pairs" \
      --out "$out" "${resume[@]}" >> "$out.log" 2>&1 \
      || { echo "train failed $seed" >> "$W/progress.log"; exit 1; }
    touch "$out.trained"
  fi
  for s in d s; do
    [ -f "$out.$s.json" ] || "$SM" evaluate --scorer "$out" --pairs "$P/$s/test.pairs" \
      --seed 42 --json "$out.$s.json" >> "$out.log" 2>&1 \
      || { echo "evaluate failed $seed $s" >> "$W/progress.log"; exit 1; }
  done
  echo "$(date -u +%T) done $seed" >> "$W/progress.log"
done
two_chan=$(printf "$W/two-chan-1ep-%s," "${SEEDS[@]}"); two_chan=${two_chan%,}
descriptors=$(printf "$DW/cosine-%s," 7 8 9 10 11 12); descriptors=${descriptors%,}
for name in two-chan architectures; do
  case $name in
    two-chan) members=$two_chan ;;
    architectures) members=$two_chan,$descriptors ;;
  esac
  for s in d s; do
    [ -f "$W/ensemble-$name.$s.json" ] || "$SM" evaluate --scorer "ensemble:$members" \
      --pairs "$P/$s/test.pairs" --seed 42 --json "$W/ensemble-$name.$s.json" \
      >> "$W/ensembles.log" 2>&1
  done
done
echo "$(date -u +%T) all done" >> "$W/progress.log"

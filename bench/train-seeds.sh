#!/usr/bin/env bash
# One recipe over several training seeds on the real data, each run evaluated on the test
# pairs of D and S: the loop every study under bench/results/ repeats, with the recipe's
# flags as arguments. Resumable: a finished run (its marker file) is skipped, a cut one
# resumed with --resume, an evaluation already written kept. Progress goes to
# WORK_DIR/progress.log, each run's output to WORK_DIR/NAME-SEED.log.
#
# Usage: bench/train-seeds.sh PAIRS_DIR WORK_DIR NAME SONARMATCH_BINARY "SEED ..." [TRAIN_FLAG ...]
#   PAIRS_DIR holds d/{train,val,test}.pairs and s/test.pairs (`sonarmatch pairs --split d|s`).
#   Example: bench/train-seeds.sh pairs work two-score-1ep target/release/sonarmatch "7 8 9" \
#              --model two-chan-score --epochs 1 --lr-schedule cosine --weight-average 0.998 \
#              --test-views mirrored
# Evaluations use bootstrap seed 42, the committed reports'.
set -u
if [ $# -lt 5 ]; then
  sed -n 2,13p "$0" >&2
  exit 2
fi
P=$1; W=$2; NAME=$3; SM=$4; read -r -a SEEDS <<< "$5"; shift 5
export SONARMATCH_NO_PROGRESS=1
mkdir -p "$W"
for seed in "${SEEDS[@]}"; do
  out=$W/$NAME-$seed
  # The marker holds the flags the run trained with: a NAME reused with other flags is
  # refused rather than its old runs and figures reported as the new recipe's.
  if [ -f "$out.trained" ] && [ "$(cat "$out.trained")" != "$*" ]; then
    echo "$out.trained: trained with flags '$(cat "$out.trained")', not '$*'; use another NAME" >&2
    exit 1
  fi
  # model.bpk is written after every epoch, so only the marker says a run has ended.
  if [ ! -f "$out.trained" ]; then
    resume=(); [ -d "$out" ] && resume=(--resume)
    rm -f "$out.d.json" "$out.s.json"
    echo "$(date -u +%T) train $NAME $seed ${resume[*]+${resume[*]}}" >> "$W/progress.log"
    "$SM" train "$@" --seed "$seed" --train "$P/d/train.pairs" --val "$P/d/val.pairs" \
      --out "$out" ${resume[@]+"${resume[@]}"} >> "$out.log" 2>&1 \
      || { echo "$(date -u +%T) train failed $NAME $seed" >> "$W/progress.log"; exit 1; }
    echo "$*" > "$out.trained"
  fi
  for s in d s; do
    [ -f "$out.$s.json" ] || "$SM" evaluate --scorer "$out" --pairs "$P/$s/test.pairs" \
      --seed 42 --json "$out.$s.json" >> "$out.log" 2>&1 \
      || { echo "$(date -u +%T) evaluate failed $NAME $seed $s" >> "$W/progress.log"; exit 1; }
  done
  echo "$(date -u +%T) done $NAME $seed" >> "$W/progress.log"
done
echo "$(date -u +%T) all done $NAME" >> "$W/progress.log"

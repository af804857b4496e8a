#!/usr/bin/env bash
# Issue 13 section 4: cosine learning-rate decay (`train --lr-schedule cosine`) for
# two-chan-class, the paper's strongest network, at its default recipe (5 epochs, batch 128,
# Adam 1e-3, dropout 0.5, the epoch kept by validation AUC) against the same at a constant
# rate, same seeds and pairs (the committed report's, seed 42), one after another on this CPU.
# The test pairs of D are watched (AUC logged every epoch, never used for selection) to see
# which epoch validation keeps and which one D would have wanted. Each run is evaluated as
# trained and mirrored at test time (`mirrored:RUN`), on D and S. Resumable: a finished run
# is skipped, a cut one resumed. Usage: run.sh PAIRS_DIR WORK_DIR SONARMATCH_BINARY [RECIPE:SEED ...]
set -u
P=$1; W=$2; SM=$3; shift 3
SPECS=("$@")
[ ${#SPECS[@]} -gt 0 ] || SPECS=(constant:7 cosine:7 constant:8 cosine:8 constant:9 cosine:9)
export SONARMATCH_NO_PROGRESS=1
mkdir -p "$W"
for spec in "${SPECS[@]}"; do
  schedule=${spec%%:*}; seed=${spec##*:}
  out=$W/$schedule-$seed
  # model.bpk is written after every epoch, so only the marker says a run has ended.
  if [ ! -f "$out.trained" ]; then
    resume=(); [ -d "$out" ] && resume=(--resume)
    echo "$(date -u +%T) train $spec ${resume[*]}" >> "$W/progress.log"
    "$SM" train --model two-chan-class --seed "$seed" --lr-schedule "$schedule" \
      --watch "$P/d/test.pairs" --train "$P/d/train.pairs" --val "$P/d/val.pairs" \
      --out "$out" "${resume[@]}" >> "$out.log" 2>&1 \
      || { echo "train failed $spec" >> "$W/progress.log"; exit 1; }
    touch "$out.trained"
  fi
  for s in d s; do
    [ -f "$out.$s.json" ] || "$SM" evaluate --scorer "$out" --scorer "mirrored:$out" \
      --pairs "$P/$s/test.pairs" --seed 42 --json "$out.$s.json" >> "$out.log" 2>&1 \
      || { echo "evaluate failed $spec $s" >> "$W/progress.log"; exit 1; }
  done
  echo "$(date -u +%T) done $spec" >> "$W/progress.log"
done
echo "$(date -u +%T) all done" >> "$W/progress.log"

#!/usr/bin/env bash
# Issue 13 section 2: siamese-class, Glorot-uniform (zero biases) against burn's default
# initialisation, the committed report's pairs (seed 42), the paper's budget (5 epochs,
# batch 128, dropout 0.5, swaps apart). Default seed 42 is the committed report's run.
# Resumable: a finished run is skipped, a cut one resumed.
export SONARMATCH_NO_PROGRESS=1
P=/work/rep-1223/work/pairs
SM=/work/bg/sm
for spec in glorot:42 default:43 glorot:43 default:44 glorot:44; do
  init=${spec%%:*}; seed=${spec##*:}
  out=/work/bg/sc-$init-$seed
  if [ ! -f $out/model.bpk ]; then
    if [ -d $out ]; then extra=--resume; else extra=; fi
    echo "$(date -u +%T) train $init $seed $extra" >> /work/bg/progress.log
    $SM train --model siamese-class --init $init --seed $seed --watch $P/d/test.pairs \
      --train $P/d/train.pairs --val $P/d/val.pairs --out $out $extra >> $out.log 2>&1 || { echo "train failed $spec" >> /work/bg/progress.log; exit 1; }
  fi
  for s in d s; do
    [ -f $out.$s.json ] || $SM evaluate --scorer $out --pairs $P/$s/test.pairs --seed 42 --json $out.$s.json >> $out.log 2>&1
  done
  echo "$(date -u +%T) done $init $seed" >> /work/bg/progress.log
done
echo "$(date -u +%T) all done" >> /work/bg/progress.log

#!/usr/bin/env bash
# siamese-score, training seed 43, the committed report's pairs: swaps together, then apart.
export SONARMATCH_NO_PROGRESS=1
P=/work/rt/together/work/pairs
for b in siamese-together apart; do
  out=/work/rt/score43-$b
  [ -f $out/model.bpk ] || /work/sm-e2da train --model siamese-score --seed 43 --swap-batching $b \
     --train $P/d/train.pairs --val $P/d/val.pairs --out $out > $out.log 2>&1
  for s in d s; do
    /work/sm-e2da evaluate --scorer $out --pairs $P/$s/test.pairs --seed 42 --json $out.$s.json >> $out.log 2>&1
  done
done
echo done

#!/usr/bin/env bash
# Test-time views of the siamese-class runs (issue 13 section 4): mirrored, on D and S,
# for each run once its plain evaluation exists. Resumable (done files are skipped).
export SONARMATCH_NO_PROGRESS=1
P=/work/rep-1223/work/pairs
SM=/work/main/target/release/sonarmatch
cp $SM /work/bg/sm-views; SM=/work/bg/sm-views
for spec in default:42 glorot:42 default:43 glorot:43 default:44 glorot:44; do
  init=${spec%%:*}; seed=${spec##*:}
  if [ $spec = default:42 ]; then run=/work/rep-1223/work/runs/siamese-class; ready=$run/model.bpk
  else run=/work/bg/sc-$init-$seed; ready=$run.s.json; fi
  while [ ! -f $ready ]; do sleep 30; done
  for s in d s; do
    out=/work/bg/views-sc-$init-$seed.mirrored.$s.json
    [ -f $out ] || $SM evaluate --scorer mirrored:$run --pairs $P/$s/test.pairs --seed 42 --json $out >> /work/bg/views.log 2>&1
  done
  echo "$(date -u +%T) views done $spec" >> /work/bg/progress.log
done

#!/usr/bin/env bash
set -u
while [ ! -f /work/ts/ensemble-architectures.s.json ]; do sleep 20; done
P=/work/rep-1223/work/pairs
cd /work/main
bench/train-seeds.sh $P /work/t3 two-score-1ep /work/sm-s24 "7 8 9 10 11 12" \
  --model two-chan-score --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored || exit 1
runs() { for s in 7 8 9 10 11 12; do printf "%s " "$1-$s"; done; }
bench/ensemble.sh $P /work/t3/ens-two-score /work/sm-s24 $(runs /work/t3/two-score-1ep)
bench/ensemble.sh $P /work/t3/ens-three-arch /work/sm-s24 $(runs /work/t3/two-score-1ep) $(runs /work/ts/two-chan-1ep) $(runs /work/lr/cosine)
echo "$(date -u +%T) queue done" >> /work/t3/progress.log

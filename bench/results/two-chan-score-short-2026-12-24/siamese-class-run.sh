#!/usr/bin/env bash
set -u
P=/work/rep-1223/work/pairs
cd /work/main
bench/train-seeds.sh $P /work/t4 siamese-class-1ep /work/sm-s24 "7 8 9" \
  --model siamese-class --epochs 1 --lr-schedule cosine --weight-average 0.998 --test-views mirrored || exit 1
runs() { for s in $2; do printf "%s " "$1-$s"; done; }
bench/ensemble.sh $P /work/t4/ens-siamese-class /work/sm-s24 $(runs /work/t4/siamese-class-1ep "7 8 9")
bench/ensemble.sh $P /work/t4/ens-four-arch-7-9 /work/sm-s24 $(runs /work/t4/siamese-class-1ep "7 8 9") $(runs /work/t3/two-score-1ep "7 8 9") $(runs /work/ts/two-chan-1ep "7 8 9") $(runs /work/lr/cosine "7 8 9")
bench/ensemble.sh $P /work/t4/ens-three-arch-7-9 /work/sm-s24 $(runs /work/t3/two-score-1ep "7 8 9") $(runs /work/ts/two-chan-1ep "7 8 9") $(runs /work/lr/cosine "7 8 9")
bench/ensemble.sh $P /work/t4/ens-two-arch-7-9 /work/sm-s24 $(runs /work/ts/two-chan-1ep "7 8 9") $(runs /work/lr/cosine "7 8 9")
echo "$(date -u +%T) queue done" >> /work/t4/progress.log

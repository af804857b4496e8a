#!/usr/bin/env bash
# The siamese classifiers on the demo's pairs: variants x seeds, their steps only, as run
# on 2026-12-23 (BENCHMARKS.md, "The siamese classifiers at the demo's budget").
# /work/dmf-S/data is `sonarmatch demo --seed S`'s synthetic data (DIR/data); BIN is
# commit 3201f88's release binary. `reproduce --quick --seed S` on it draws the demo's pairs.
BIN=/work/sx/sonarmatch
export SONARMATCH_NO_PROGRESS=1
for v in "$@"; do
  case $v in
    base) flags=(--init siamese-he);;
    lr5) flags=(--init siamese-he --lr 5e-4);;
    lr2) flags=(--init siamese-he --lr 2e-3);;
    b16) flags=(--init siamese-he --batch 16);;
    apart) flags=(--init siamese-he --swap-batching apart);;
    ep3lr2) flags=(--init siamese-he --lr 2e-3 --epochs 3);;
    ep3) flags=(--init siamese-he --epochs 3);;
    glorot) flags=(--init glorot);;
    *) echo "unknown $v"; exit 1;;
  esac
  for s in 42 1 2 3 4; do
    out=/work/sx/$v-$s
    [ -f $out/report/results.json ] && continue
    echo "== $v seed $s $(date +%T)"
    $BIN reproduce --quick --seed $s --data /work/dmf-$s/data --out $out/report "${flags[@]}" \
      --steps pairs,siamese-class,siamese-score > $out.log 2>&1 || echo "FAILED $v $s"
  done
done
echo "== done $(date +%T)"

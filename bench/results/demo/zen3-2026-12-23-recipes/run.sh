#!/usr/bin/env bash
# The networks on the demo's pairs under other recipes, their steps only, as run on
# 2026-12-23 night (BENCHMARKS.md, "The recipe search").
# /work/dmf-S/data is `sonarmatch demo --seed S`'s synthetic data (DIR/data); BIN a
# release build of this commit's parent or later. `reproduce --quick --seed S` on it draws
# the demo's pairs. The runs were made with a scratch build that set the dropout from an
# environment variable (the `--dropout` option came after them, to the same field);
# do0hn15 seed 42 was run again with the option and gave the same figures.
# "base" is in ../zen3-2026-12-23-siamese (the paper's dropout 0.5, every pair weighing 1).
# Since commit 3120d4d `--quick` itself is do0hn15's recipe, so the old recipes need
# `--dropout 0.5 --hard-negative-weight 1` with it.
BIN=${BIN:-target/release/sonarmatch}
export SONARMATCH_NO_PROGRESS=1
siamese=pairs,siamese-class,siamese-score
others=pairs,two-chan-class,two-chan-score,siamese-descriptor
for v in "$@"; do
  steps=$siamese
  case $v in
    p6k) flags=(--dropout 0.5 --hard-negative-weight 1 --max-train-pairs 6000);;
    hn2) flags=(--dropout 0.5 --hard-negative-weight 2);;
    do0) flags=(--dropout 0 --hard-negative-weight 1);;
    do0ep3) flags=(--dropout 0 --hard-negative-weight 1 --epochs 3);;
    do0hn15) flags=(--dropout 0 --hard-negative-weight 1.5);;
    do0hn15ep3) flags=(--dropout 0 --hard-negative-weight 1.5 --epochs 3);;
    o-do0hn15) flags=(--dropout 0 --hard-negative-weight 1.5); steps=$others;;
    *) echo "unknown $v"; exit 1;;
  esac
  for s in 42 1 2 3 4; do
    out=/work/sx/$v-$s
    [ -f $out/report/results.json ] && continue
    echo "== $v seed $s $(date +%T)"
    $BIN reproduce --quick --seed $s --data /work/dmf-$s/data --out $out/report --init siamese-he \
      "${flags[@]}" --steps $steps > $out.log 2>&1 || echo "FAILED $v $s"
  done
done

#!/usr/bin/env bash
# Seeds x variants of the networks on the real data: train, then score test splits D and S.
#
# Usage: bench/ablations.sh SONARMATCH_BIN WORK_DIR DATA_DIR RUN_SPEC [RUN_SPEC ...]
#   RUN_SPEC = MODEL:INIT:SEED, e.g. two-chan-class:glorot:1
#
# Resumable: pairs are made once (seed 42, as `reproduce`), a run whose d.json and s.json
# exist is skipped, and a run killed mid-training continues from its last epoch
# (`train --resume`). Each run's evaluation goes to WORK_DIR/runs/NAME/{d,s}.json and its
# scores to {d,s}.csv (bench/seeds_auc.py averages them); a summary line per run is
# appended to WORK_DIR/summary.tsv. Log to a file and run under nohup: hours on 2 cores.
set -euo pipefail
bin=$1 work=$2 data=$3
shift 3
mkdir -p "$work"
pairs=$work/pairs
for split in d s; do
  if [ ! -f "$pairs/$split/test.pairs" ]; then
    rm -rf "$pairs/$split"
    "$bin" pairs --data "$data" --split "$split" --seed 42 --out "$pairs/$split"
  fi
done
for spec in "$@"; do
  IFS=: read -r model init seed <<<"$spec"
  name="$model-$init-seed$seed"
  run=$work/runs/$name
  if [ -f "$run/d.json" ] && [ -f "$run/s.json" ]; then
    echo "$name: done already"
    continue
  fi
  resume=()
  [ -f "$run/config.json" ] && resume=(--resume)
  started=$(date +%s)
  echo "$name: training ($(date -u +%H:%M:%S))"
  "$bin" train --model "$model" --init "$init" --seed "$seed" \
    --train "$pairs/d/train.pairs" --val "$pairs/d/val.pairs" --out "$run" "${resume[@]}"
  trained=$(date +%s)
  for split in d s; do
    "$bin" evaluate --scorer "$run" --pairs "$pairs/$split/test.pairs" \
      --json "$run/$split.json.tmp" --scores "$run/$split.csv"
    mv "$run/$split.json.tmp" "$run/$split.json"
  done
  auc() { python3 -c 'import json,sys; print(round(json.load(open(sys.argv[1]))["auc"], 4))' "$1"; }
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$model" "$init" "$seed" "$(auc "$run/d.json")" \
    "$(auc "$run/s.json")" "$((trained - started))" "$(date -u +%FT%TZ)" >>"$work/summary.tsv"
  echo "$name: D $(auc "$run/d.json"), S $(auc "$run/s.json"), trained in $((trained - started)) s"
done

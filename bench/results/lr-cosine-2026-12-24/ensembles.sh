#!/usr/bin/env bash
# The six seeds of each recipe of run.sh as one ensemble (each member scored as its run
# records: mirrored), on D and S. Usage: ensembles.sh PAIRS_DIR WORK_DIR SONARMATCH_BINARY
set -eu
P=$1; W=$2; SM=$3
export SONARMATCH_NO_PROGRESS=1
for recipe in best cosine; do
  members=$(printf "$W/$recipe-%s," 7 8 9 10 11 12); members=${members%,}
  for s in d s; do
    out=$W/ensemble-$recipe.$s.json
    [ -f "$out" ] || "$SM" evaluate --scorer "ensemble:$members" --pairs "$P/$s/test.pairs" \
      --seed 42 --json "$out" >> "$W/ensembles.log" 2>&1
  done
done

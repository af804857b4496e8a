#!/usr/bin/env bash
# Ensembles of run.sh's runs, mirrored at test time (`mirrored:ensemble:...`), on D and S:
# each schedule's three two-chan-class seeds, and the three cosine two-chan-class runs with
# the six cosine descriptor runs of bench/results/lr-cosine-2026-12-24 (`--model best`,
# seeds 7-12, which score mirrored by themselves: mirroring them again gives the same
# scores), two architectures as one ensemble.
# Usage: ensembles.sh PAIRS_DIR WORK_DIR DESCRIPTOR_WORK_DIR SONARMATCH_BINARY
set -eu
P=$1; W=$2; DW=$3; SM=$4
export SONARMATCH_NO_PROGRESS=1
two_chan() { printf "$W/$1-%s," 7 8 9; }
descriptors=$(printf "$DW/cosine-%s," 7 8 9 10 11 12); descriptors=${descriptors%,}
for name in constant cosine architectures; do
  case $name in
    constant|cosine) members=$(two_chan "$name"); members=${members%,} ;;
    architectures) members=$(two_chan cosine)$descriptors ;;
  esac
  for s in d s; do
    out=$W/ensemble-$name.$s.json
    [ -f "$out" ] || "$SM" evaluate --scorer "mirrored:ensemble:$members" \
      --pairs "$P/$s/test.pairs" --seed 42 --json "$out" >> "$W/ensembles.log" 2>&1
  done
done

#!/usr/bin/env bash
# Several run folders as one ensemble (`evaluate --scorer ensemble:RUN,...`: the mean of
# the members' match probabilities, each member scoring as its run records), on the test
# pairs of D and S. Writes OUT_PREFIX.d.json and OUT_PREFIX.s.json and the members' list,
# OUT_PREFIX.members; an evaluation already written for the same members is kept, so a cut
# run resumes (other members redo both).
#
# Usage: bench/ensemble.sh PAIRS_DIR OUT_PREFIX SONARMATCH_BINARY RUN_DIR...
set -u
if [ $# -lt 4 ]; then
  sed -n 2,8p "$0" >&2
  exit 2
fi
P=$1; OUT=$2; SM=$3; shift 3
members=$(IFS=,; echo "$*")
export SONARMATCH_NO_PROGRESS=1
mkdir -p "$(dirname "$OUT")"
if [ "$(cat "$OUT.members" 2>/dev/null)" != "$members" ]; then
  rm -f "$OUT.d.json" "$OUT.s.json"
  echo "$members" > "$OUT.members"
fi
for s in d s; do
  [ -f "$OUT.$s.json" ] && continue
  "$SM" evaluate --scorer "ensemble:$members" --pairs "$P/$s/test.pairs" --seed 42 \
    --json "$OUT.$s.json" >> "$OUT.log" 2>&1 \
    || { echo "ensemble failed on $s: see $OUT.log" >&2; exit 1; }
done

#!/usr/bin/env bash
# Runs the seeded mutation fuzzer (crates/sonarmatch-cli/tests/fuzz.rs) on one target for a
# while. Targets: xml, png, pairs, net-config, learned-config, state, or all (the time is
# split between them). The seed is the clock unless FUZZ_SEED is set; a crash prints its
# case seed, and the run fails.
#
#   bench/fuzz.sh TARGET SECONDS
#   bench/fuzz.sh png 600
#   FUZZ_SEED=12345 bench/fuzz.sh all 60
set -euo pipefail
if [ $# -ne 2 ]; then
    echo "usage: $0 TARGET SECONDS   (TARGET: xml png pairs net-config learned-config state all)" >&2
    exit 2
fi
cd "$(dirname "$0")/.."
FUZZ_TARGET="$1" FUZZ_SECONDS="$2" SONARMATCH_NO_PROGRESS=1 \
    cargo test -p sonarmatch-cli --test fuzz -- --ignored --nocapture fuzz_for_a_while

#!/usr/bin/env bash
# Index build time, memory, query latency and recall@10 of exact search and the HNSW graph
# at 10^4, 10^5 and 10^6 synthetic 96-wide descriptors (bench/retrieval_bench.rs), one
# process each, on THREADS threads; one JSON line each in target/bench/retrieval-scale.jsonl.
#
# Usage: bench/retrieval-scale.sh [THREADS (default 2)] [SIZES (default "10000 100000 1000000")]
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-2}
sizes=${2:-"10000 100000 1000000"}
cargo build --release -p sonarmatch-core --example retrieval_bench --features hnsw --locked
mkdir -p target/bench
out=target/bench/retrieval-scale.jsonl
: > "$out.tmp"
echo "load before: $(cat /proc/loadavg)" >&2
for n in $sizes; do
  for kind in exact hnsw; do
    RAYON_NUM_THREADS="$threads" target/release/examples/retrieval_bench --size "$n" --kind "$kind" \
      | tee -a "$out.tmp"
  done
done
echo "load after: $(cat /proc/loadavg)" >&2
mv "$out.tmp" "$out"

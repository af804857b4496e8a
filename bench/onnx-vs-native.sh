#!/usr/bin/env bash
# sonarmatch's inference against ONNX Runtime (what an onboard user would pick) on the
# exported network: one process, the same pairs, batch 128, THREADS threads each.
#
# Usage: bench/onnx-vs-native.sh RUN_DIR PAIRS_FILE [THREADS (default 2)]
# Builds the release binary and the Python package into bench/.venv-onnx (onnxruntime and
# numpy from PyPI on first use), exports RUN_DIR, and writes target/bench/onnx-<model>.json.
set -euo pipefail
cd "$(dirname "$0")/.."
run=$1 pairs=$2 threads=${3:-2}
venv=bench/.venv-onnx
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q --upgrade pip
"$venv/bin/pip" install -q numpy onnxruntime
CARGO_TARGET_DIR="$PWD/target" "$venv/bin/pip" install -q ./python
cargo build --release -p sonarmatch-cli --locked
mkdir -p target/bench
model=$(basename "$run")
target/release/sonarmatch export --model "$run" --out "target/bench/$model.onnx" --force
echo "load before: $(cat /proc/loadavg)" >&2
RAYON_NUM_THREADS="$threads" OMP_NUM_THREADS="$threads" "$venv/bin/python" bench/onnx_vs_native.py \
  "$run" "target/bench/$model.onnx" "$pairs" "$threads" "target/bench/onnx-$model.json"
echo "load after: $(cat /proc/loadavg)" >&2

#!/usr/bin/env bash
# Descriptors a second of a siamese-descriptor run against the same branch in PyTorch, one
# process, the same patches and threads (bench/descriptors_vs_pytorch.py).
#
# Usage: bench/descriptors-vs-pytorch.sh RUN_DIR PAIRS_FILE [THREADS (default 2)]
# Uses bench/.venv (PyTorch from PyPI, shared with compare-pytorch.sh) and installs the
# Python package into it; writes target/bench/descriptors-vs-pytorch.json.
set -euo pipefail
cd "$(dirname "$0")/.."
run=$1 pairs=$2 threads=${3:-2}
venv=bench/.venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import torch" 2>/dev/null || "$venv/bin/pip" install -q torch numpy
CARGO_TARGET_DIR="$PWD/target" "$venv/bin/pip" install -q ./python
mkdir -p target/bench
echo "load before: $(cat /proc/loadavg)" >&2
RAYON_NUM_THREADS="$threads" OMP_NUM_THREADS="$threads" "$venv/bin/python" \
  bench/descriptors_vs_pytorch.py "$run" "$pairs" "$threads" target/bench/descriptors-vs-pytorch.json
echo "load after: $(cat /proc/loadavg)" >&2

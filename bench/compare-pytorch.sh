#!/usr/bin/env bash
# Times sonarmatch's four networks against the same networks in PyTorch, on the same
# batch sizes and thread count, and writes target/bench/compare.json:
#   { "two-chan-class": { "sonarmatch": {train_pairs_s, infer_pairs_s, latency_b1_ms, ...},
#                         "pytorch":    {...} }, ... }
# then prints the sonarmatch/PyTorch ratios (above 1 is sonarmatch faster; for latency,
# the ratio is PyTorch's latency over sonarmatch's, so above 1 is better too), and the same
# for sonarmatch without its kernels (burn's own conv, ReLU and pooling: the "before"),
# with BEFORE=1.
#
# Usage: bench/compare-pytorch.sh [THREADS (default 2)] [sonarmatch device: cpu|ndarray]
# BEFORE=1 also times burn's own convolution (the "before" column): off by default, since
# it trained two-chan-class at 23 pairs/s on the Zen 5 of 2026-12-25 (minutes a network).
# Creates bench/.venv with PyTorch from PyPI on first use (a large download).
set -euo pipefail
cd "$(dirname "$0")/.."
THREADS="${1:-2}"
DEVICE="${2:-cpu}"
OUT=target/bench
mkdir -p "$OUT"

VENV=bench/.venv
# The venv is shared with the other benches, so look for torch itself, not the venv.
if ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
    [ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
    "$VENV/bin/pip" install --quiet --upgrade pip
    "$VENV/bin/pip" install --quiet torch
fi

FEATURES=()
if [ "$DEVICE" = ndarray ]; then FEATURES=(--features ndarray); fi
if [ "$DEVICE" = wgpu ]; then FEATURES=(--features wgpu); fi
cargo build --release -p sonarmatch-nets --example bench_nets "${FEATURES[@]}"
TARGET_DIR="${CARGO_TARGET_DIR:-target}"

echo "sonarmatch ($DEVICE, $THREADS threads):" >&2
RAYON_NUM_THREADS="$THREADS" "$TARGET_DIR/release/examples/bench_nets" "$OUT/sonarmatch.json" "$DEVICE"
rm -f "$OUT/sonarmatch-burn-conv.json"
if [ "${BEFORE:-0}" = 1 ]; then
    echo "sonarmatch before its kernels: burn's own conv, ReLU, pooling ($DEVICE, $THREADS threads):" >&2
    SONARMATCH_REFERENCE_CONV=1 RAYON_NUM_THREADS="$THREADS" "$TARGET_DIR/release/examples/bench_nets" "$OUT/sonarmatch-burn-conv.json" "$DEVICE"
fi
echo "pytorch ($THREADS threads):" >&2
OMP_NUM_THREADS="$THREADS" MKL_NUM_THREADS="$THREADS" \
    "$VENV/bin/python" bench/bench_pytorch.py "$OUT/pytorch.json" "$THREADS"

python3 - "$OUT" "$THREADS" <<'PY'
import json, os, sys
out, threads = sys.argv[1], int(sys.argv[2])
sm = json.load(open(os.path.join(out, "sonarmatch.json")))
pt = json.load(open(os.path.join(out, "pytorch.json")))
before_path = os.path.join(out, "sonarmatch-burn-conv.json")
before = json.load(open(before_path)) if os.path.exists(before_path) else {}
# bench_pytorch.py has the paper's four networks; bench_nets also times siamese-descriptor,
# which has no PyTorch side here (bench/descriptors-vs-pytorch.sh compares its branch).
compare = {name: {"sonarmatch": sm[name], "pytorch": pt[name], "threads": threads}
           for name in sm if name in pt}
for name, c in compare.items():
    if name in before:
        c["sonarmatch_burn_conv"] = before[name]
tmp = os.path.join(out, "compare.json.tmp")
json.dump(compare, open(tmp, "w"), indent=2)
os.replace(tmp, os.path.join(out, "compare.json"))
print(f"{'network':>15} | {'train pairs/s':>21} | {'infer pairs/s':>21} | {'latency b1 ms':>21}")
print(f"{'':>15} | {'sm':>6} {'pt':>6} {'ratio':>7} | {'sm':>6} {'pt':>6} {'ratio':>7} | {'sm':>6} {'pt':>6} {'ratio':>7}")
for name, c in compare.items():
    s, p = c["sonarmatch"], c["pytorch"]
    print(f"{name:>15} | {s['train_pairs_s']:6.0f} {p['train_pairs_s']:6.0f} {s['train_pairs_s']/p['train_pairs_s']:6.2f}x"
          f" | {s['infer_pairs_s']:6.0f} {p['infer_pairs_s']:6.0f} {s['infer_pairs_s']/p['infer_pairs_s']:6.2f}x"
          f" | {s['latency_b1_ms']:6.2f} {p['latency_b1_ms']:6.2f} {p['latency_b1_ms']/s['latency_b1_ms']:6.2f}x")
if before:
    print("before the kernels (burn's conv/ReLU/pool on the same backend), ratio to PyTorch:")
for name, c in compare.items():
    if "sonarmatch_burn_conv" not in c:
        continue
    b, p = c["sonarmatch_burn_conv"], c["pytorch"]
    print(f"{name:>15} | train {b['train_pairs_s']:6.0f} ({b['train_pairs_s']/p['train_pairs_s']:.2f}x)"
          f" | infer {b['infer_pairs_s']:6.0f} ({b['infer_pairs_s']/p['infer_pairs_s']:.2f}x)"
          f" | latency {b['latency_b1_ms']:5.2f} ms")
s0 = next(iter(compare.values()))["sonarmatch"]
print(f"matrix-product peak: {s0['matmul_peak_gflop_s']:.0f} GFLOP/s; inference as a fraction of it:",
      ", ".join(f"{n} {c['sonarmatch']['infer_peak_fraction']:.0%}" for n, c in compare.items()))
print(f"written {os.path.join(out, 'compare.json')}")
PY

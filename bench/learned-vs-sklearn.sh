#!/usr/bin/env bash
# Trains sonarmatch's four learned baselines and scikit-learn's same four models on the same
# features and hyper-parameters, in one run, and prints fit + predict time and test AUC of
# both sides with the ratios (sklearn time / sonarmatch time: above 1 is sonarmatch faster).
# Writes target/bench/learned/{sonarmatch,sklearn}-METHOD.json and time-*-METHOD.
#
# Usage: bench/learned-vs-sklearn.sh PAIRS_DIR [TREES (100)] [SVM_ROWS (10000)] [SEED (1)]
#   (the defaults are sonarmatch's own: 100 trees on all rows, 10,000 kernel-machine rows)
#   PAIRS_DIR holds train.pairs, val.pairs, test.pairs (`sonarmatch pairs --split d --out DIR`).
# METHODS="svm-class svr-score" runs only those (results already in the folder still print).
# Creates bench/.venv with numpy, scikit-learn and safetensors from PyPI on first use.
set -euo pipefail
cd "$(dirname "$0")/.."
DIR="${1:?usage: bench/learned-vs-sklearn.sh PAIRS_DIR [TREES] [SVM_ROWS] [SEED]}"
TREES="${2:-100}"
SVM_ROWS="${3:-10000}"
SEED="${4:-1}"
SIDE=24
OUT=target/bench/learned
mkdir -p "$OUT"

VENV=bench/.venv
if ! "$VENV/bin/python" -c "import numpy, sklearn, safetensors" 2>/dev/null; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install --quiet numpy scikit-learn safetensors
fi

cargo build --release -p sonarmatch-cli
BIN="${CARGO_TARGET_DIR:-target}/release/sonarmatch"
export SONARMATCH_NO_PROGRESS=1 RAYON_NUM_THREADS=2

# Each method is one process on each side; /usr/bin/time records its CPU seconds (user +
# system), which stay meaningful on a shared, loaded machine where wall time does not.
for METHOD in ${METHODS:-rf-class svm-class rf-score svr-score}; do
    echo "sonarmatch $METHOD:" >&2
    /usr/bin/time -f "%U %S %e" -o "$OUT/time-sonarmatch-$METHOD" \
        "$BIN" baseline train --method "$METHOD" --train "$DIR/train.pairs" --val "$DIR/val.pairs" \
        --test "$DIR/test.pairs" --out "$OUT/run-$METHOD" --trees "$TREES" \
        --svm-subset "$SVM_ROWS" --feature-side "$SIDE" --seed "$SEED" \
        --report "$OUT/sonarmatch-$METHOD.json"
    echo "scikit-learn $METHOD:" >&2
    OMP_NUM_THREADS=2 /usr/bin/time -f "%U %S %e" -o "$OUT/time-sklearn-$METHOD" \
        "$VENV/bin/python" bench/learned_vs_sklearn.py "$METHOD" "$DIR/train.pairs" \
        "$DIR/val.pairs" "$DIR/test.pairs" "$OUT/sklearn-$METHOD.json" "$SIDE" "$TREES" \
        "$SVM_ROWS" "$SEED"
done

python3 - "$OUT" "$TREES" "$SVM_ROWS" <<'PY'
import json, os, sys
out, trees, rows = sys.argv[1], sys.argv[2], sys.argv[3]
def cpu(side, m):
    u, s, e = open(os.path.join(out, f"time-{side}-{m}")).read().split()[-3:]
    return float(u) + float(s), float(e)
print("| Method | sonarmatch CPU s (wall s) | scikit-learn CPU s (wall s) | CPU ratio sklearn/sonarmatch "
      "| sonarmatch fit + predict wall s | scikit-learn fit + predict wall s | AUC sonarmatch | AUC scikit-learn "
      "| acc. sonarmatch | acc. scikit-learn |")
print("|---|---|---|---|---|---|---|---|---|---|")
for m in ["rf-class", "rf-score", "svm-class", "svr-score"]:
    if not os.path.exists(os.path.join(out, f"sklearn-{m}.json")):
        continue
    s = json.load(open(os.path.join(out, f"sonarmatch-{m}.json")))
    k = json.load(open(os.path.join(out, f"sklearn-{m}.json")))
    sc, sw = cpu("sonarmatch", m)
    kc, kw = cpu("sklearn", m)
    print(f"| {m} | {sc:.1f} ({sw:.1f}) | {kc:.1f} ({kw:.1f}) | {kc / sc:.2f} "
          f"| {s['fit_seconds']:.1f} + {s['predict_seconds']:.1f} "
          f"| {k['fit_seconds']:.1f} + {k['predict_seconds']:.1f} "
          f"| {s['test_auc']:.3f} | {k['test_auc']:.3f} "
          f"| {100 * s['test_accuracy']:.1f} | {100 * k['test_accuracy']:.1f} |")
print(f"\n(trees {trees}, SVM training rows {rows}; CPU and wall seconds of the whole process: "
      "reading the pair files, features, fit, predict)")
PY

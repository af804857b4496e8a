"""scikit-learn's side of bench/learned-vs-sklearn.sh.

Computes sonarmatch's learned-baseline features from the same .pairs files (both patches
box-averaged to SIDExSIDE, scaled to [0, 1], concatenated; with swap, every training pair
also as (B, A)), trains the same four models with the same hyper-parameters, and writes
one JSON object per method: fit seconds (features included), predict seconds, test AUC and
accuracy at 0.5.

Usage: learned_vs_sklearn.py METHOD TRAIN.pairs VAL.pairs TEST.pairs OUT.json SIDE TREES SVM_ROWS SEED
One method a process, so that the calling script can measure each one's CPU time.
"""

import json
import sys
import time

import numpy as np
from safetensors.numpy import load_file
from sklearn.ensemble import RandomForestClassifier, RandomForestRegressor
from sklearn.metrics import roc_auc_score
from sklearn.svm import SVC, SVR

PATCH = 96
CALIBRATION_MAX = 2000  # sonarmatch's DEFAULT_CALIBRATION_MAX


def load(path):
    t = load_file(path)
    return t["patches"], t["pairs"].astype(np.int64), t["labels"].astype(np.int64)


def down(patches, side):
    k = PATCH // side
    p = patches.reshape(len(patches), side, k, side, k).astype(np.float64)
    return (p.mean(axis=(2, 4)) / 255.0).reshape(len(patches), side * side).astype(np.float32)


def features(data, side, swap, rows=None):
    patches, pairs, labels = data
    if rows is not None:
        pairs, labels = pairs[rows], labels[rows]
    d = down(patches, side)
    a, b = d[pairs[:, 0]], d[pairs[:, 1]]
    x = np.concatenate([a, b], axis=1)
    if not swap:
        return x, labels
    xs = np.concatenate([b, a], axis=1)
    out = np.empty((2 * len(x), x.shape[1]), dtype=np.float32)
    out[0::2], out[1::2] = x, xs  # each pair followed by its swap, as in sonarmatch
    return out, np.repeat(labels, 2)


def platt(decisions, labels):
    """Platt's sigmoid, fitted as libsvm does (sklearn's own implementation)."""
    from sklearn.calibration import _sigmoid_calibration

    a, b = _sigmoid_calibration(decisions, labels)
    return lambda f: 1.0 / (1.0 + np.exp(a * f + b))


def main():
    method, train_p, val_p, test_p, out_path = sys.argv[1:6]
    side, trees, svm_rows, seed = (int(v) for v in sys.argv[6:10])
    train, val, test = load(train_p), load(val_p), load(test_p)
    rng = np.random.default_rng(seed)
    xt, yt = features(test, side, False)
    results = {}

    def run(name, fit, predict):
        if name != method:
            return
        t0 = time.perf_counter()
        model = fit()
        fit_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        s = predict(model, xt)
        predict_s = time.perf_counter() - t0
        results.update({
            "fit_seconds": fit_s,
            "predict_seconds": predict_s,
            "test_auc": float(roc_auc_score(yt, s)),
            "test_accuracy": float(np.mean((s > 0.5) == (yt == 1))),
        })
        print(name, results, file=sys.stderr, flush=True)

    forest = dict(n_estimators=trees, max_features="sqrt", min_samples_leaf=1,
                  max_depth=None, n_jobs=2, random_state=seed)

    def fit_rf(cls):
        def fit():
            x, y = features(train, side, True)
            return cls(**forest).fit(x, y)
        return fit

    run("rf-class", fit_rf(RandomForestClassifier), lambda m, x: m.predict_proba(x)[:, 1])
    run("rf-score", fit_rf(RandomForestRegressor), lambda m, x: m.predict(x))

    # Same subset size as sonarmatch (rows = pairs x 2 with swap); a seeded draw of its own.
    n_pairs = len(train[2])
    subset = rng.permutation(n_pairs)[: svm_rows // 2]

    def fit_svc():
        x, y = features(train, side, True, subset)
        svc = SVC(C=1.0, kernel="rbf", gamma="scale", tol=1e-3).fit(x, y)
        cal = rng.permutation(len(val[2]))[:CALIBRATION_MAX]
        xc, yc = features(val, side, False, cal)
        return svc, platt(svc.decision_function(xc), yc)

    run("svm-class", fit_svc, lambda m, x: m[1](m[0].decision_function(x)))

    def fit_svr():
        x, y = features(train, side, True, subset)
        return SVR(C=1.0, epsilon=0.1, kernel="rbf", gamma="scale", tol=1e-3).fit(x, y.astype(np.float64))

    run("svr-score", fit_svr, lambda m, x: m.predict(x))
    with open(out_path, "w") as f:
        json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()

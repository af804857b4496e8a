"""sonarmatch's own inference against ONNX Runtime on the exported network, side by side in
one process: the same pairs, the same batch size, the same thread count.

Usage: python bench/onnx_vs_native.py RUN_DIR MODEL.onnx PAIRS_FILE THREADS OUT.json
(bench/onnx-vs-native.sh sets it up). Prints pairs/s of each and the ratio.
"""

import json
import os
import sys
import time

import numpy as np
import onnxruntime as ort

import sonarmatch as sm

run_dir, onnx_path, pairs_path, threads, out = sys.argv[1:6]
threads = int(threads)
test = sm.read_pairs(pairs_path)
a, b = test.a, test.b
n = len(test)
batch = 128
repeats = 3


def best_of(f):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


native = sm.load(run_dir)
ours = np.concatenate([native.score_batch(a[i:i + batch], b[i:i + batch]) for i in range(0, n, batch)])

options = ort.SessionOptions()
options.intra_op_num_threads = threads
options.inter_op_num_threads = 1
session = ort.InferenceSession(onnx_path, options, providers=["CPUExecutionProvider"])
af = a[:, None].astype(np.float32)
bf = b[:, None].astype(np.float32)


def run_ort():
    return np.concatenate(
        [session.run(None, {"a": af[i:i + batch], "b": bf[i:i + batch]})[0][:, 0] for i in range(0, n, batch)]
    )


theirs = run_ort()
max_diff = float(np.abs(theirs - ours).max())
t_native = best_of(lambda: [native.score_batch(a[i:i + batch], b[i:i + batch]) for i in range(0, n, batch)])
t_ort = best_of(run_ort)
result = {
    "pairs": n,
    "batch": batch,
    "threads": threads,
    "sonarmatch_pairs_s": n / t_native,
    "onnxruntime_pairs_s": n / t_ort,
    "ratio_sonarmatch_over_ort": t_ort / t_native,
    "max_abs_difference": max_diff,
    "onnxruntime": ort.__version__,
    "rayon_threads": os.environ.get("RAYON_NUM_THREADS"),
}
json.dump(result, open(out, "w"), indent=1)
print(json.dumps(result))

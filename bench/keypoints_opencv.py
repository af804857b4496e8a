#!/usr/bin/env python3
"""OpenCV's SIFT, ORB and AKAZE on the same test pairs as our matchers, same thresholds.

Reads the JSON files that `keypoints_bench` (bench/keypoints_bench.rs) wrote (one run
for all methods, or one per method), runs OpenCV with each method's tuned and default
detector thresholds on the same test pair file, and writes our figures and OpenCV's side
by side, with the time ratios (a markdown table on stdout, everything in OUT.json).

    bench/.venv/bin/python bench/keypoints_opencv.py bench/keypoints-opencv.json \
        bench/keypoints-results-*.json

Protocol, identical on both sides: describe every patch of the set once, then match
every pair (descriptors of A against B, two nearest neighbours by brute force, L2 for
SIFT and Hamming for ORB and AKAZE, Lowe's ratio test); a pair's score is its number of
good matches. Time per pair = CPU time of the process for both steps / pairs, one
thread (cv2.setNumThreads(1); keypoints_bench times ours on a one-thread pool); wall
time is recorded too, but on a shared machine only CPU time compares. Before that, the
patches are described twice more, once untimed and once timed alone (describing CPU
time / patches), as keypoints_bench does on our side.
SURF is not in OpenCV's main modules (xfeatures2d, non-free), so it has no counterpart.
"""

import hashlib
import json
import sys
import time

import cv2
import numpy as np
from safetensors.numpy import load_file

DECISION = 0.5  # a match when the number of good matches is above this: at least one


def make(method, threshold):
    if method == "sift":
        return cv2.SIFT_create(contrastThreshold=threshold), cv2.NORM_L2
    if method == "orb":
        # kornia rounds the FAST threshold to whole grey levels, as OpenCV's int does.
        return cv2.ORB_create(fastThreshold=int(round(threshold))), cv2.NORM_HAMMING
    if method == "akaze":
        return cv2.AKAZE_create(threshold=threshold), cv2.NORM_HAMMING
    raise ValueError(f"OpenCV has no {method!r} here")


def good_matches(matcher, da, db, ratio):
    if da is None or db is None or len(da) == 0 or len(db) < 2:
        return 0
    good = 0
    for m in matcher.knnMatch(da, db, k=2):
        if len(m) == 2 and m[0].distance < ratio * m[1].distance:
            good += 1
    return good


def roc_auc(scores, labels):
    """Mann-Whitney AUC, ties counting one half (same as sonarmatch's roc_auc)."""
    scores = np.asarray(scores, dtype=np.float64)
    labels = np.asarray(labels, dtype=bool)
    order = np.argsort(scores, kind="mergesort")
    sorted_scores = scores[order]
    ranks = np.empty(len(scores))
    i = 0
    while i < len(scores):
        j = i + 1
        while j < len(scores) and sorted_scores[j] == sorted_scores[i]:
            j += 1
        ranks[order[i:j]] = (i + 1 + j) / 2.0
        i = j
    p, n = labels.sum(), (~labels).sum()
    return float((ranks[labels].sum() - p * (p + 1) / 2) / (p * n))


def evaluate(method, threshold, ratio, patches, pairs, labels):
    detector, norm = make(method, threshold)
    matcher = cv2.BFMatcher(norm)
    # Describing alone, timed apart, after one untimed pass (as keypoints_bench does).
    [detector.detectAndCompute(p, None) for p in patches]
    cpu_start = time.process_time()
    [detector.detectAndCompute(p, None) for p in patches]
    describe_cpu_seconds = time.process_time() - cpu_start
    start = time.perf_counter()
    cpu_start = time.process_time()
    described = [detector.detectAndCompute(p, None) for p in patches]
    scores = [
        good_matches(matcher, described[a][1], described[b][1], ratio) for a, b in pairs
    ]
    seconds = time.perf_counter() - start
    cpu_seconds = time.process_time() - cpu_start
    scores = np.asarray(scores, dtype=np.float64)
    return {
        "detector_threshold": threshold,
        "auc": roc_auc(scores, labels),
        "accuracy": float(((scores > DECISION) == labels).mean()),
        "keypoints_per_patch": float(np.mean([len(k) for k, _ in described])),
        "pairs_with_a_match": int((scores > DECISION).sum()),
        "us_per_pair": seconds * 1e6 / len(pairs),
        "cpu_us_per_pair": cpu_seconds * 1e6 / len(pairs),
        "describe_cpu_us_per_patch": describe_cpu_seconds * 1e6 / len(patches),
    }


def cpu(figures):
    """CPU microseconds per pair; older result files of ours only have wall time."""
    return figures.get("cpu_us_per_pair", figures["us_per_pair"])


def describe(figures):
    """CPU microseconds of describing one patch, where the run measured it apart."""
    v = figures.get("describe_cpu_us_per_patch")
    return "n/a" if v is None else f"{v:.0f}"


def describe_ratio(mine, cv):
    a, b = mine.get("describe_cpu_us_per_patch"), cv.get("describe_cpu_us_per_patch")
    return "n/a" if a is None or b is None else f"{b / a:.2f}"


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def main():
    out_path, ours_paths = sys.argv[1], sys.argv[2:]
    cv2.setNumThreads(1)
    ours = None
    for path in ours_paths:
        with open(path) as f:
            run = json.load(f)
        if ours is None:
            ours = run
        elif digest(run["test"]) != digest(ours["test"]):
            raise SystemExit(f"{path}: test pairs {run['test']} differ from {ours['test']}")
        else:
            ours["methods"].update(run["methods"])
    data = load_file(ours["test"])
    patches = [np.ascontiguousarray(p) for p in data["patches"]]
    pairs = data["pairs"].astype(np.int64)
    labels = data["labels"].astype(bool)
    report = {"opencv": cv2.__version__, "test": ours["test"], "ours_threads": ours["threads"], "methods": {}}
    print(f"OpenCV {cv2.__version__}, {len(pairs)} test pairs, {len(patches)} patches")
    print("| method | thresholds | threshold | AUC ours | AUC OpenCV | kp/patch ours | kp/patch OpenCV "
          "| CPU us/pair ours | CPU us/pair OpenCV | OpenCV time / ours "
          "| describe CPU us/patch ours | OpenCV | OpenCV / ours |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for method, entry in ours["methods"].items():
        if method == "surf":
            continue
        report["methods"][method] = {}
        for which in ("default", "tuned"):
            mine = entry[which]
            cv = evaluate(method, mine["detector_threshold"], mine["ratio"], patches, pairs, labels)
            report["methods"][method][which] = {"ours": mine, "opencv": cv}
            print(f"| {method} | {which} | {mine['detector_threshold']:.4g} | {mine['auc']:.3f} | {cv['auc']:.3f} "
                  f"| {mine['keypoints_per_patch']:.1f} | {cv['keypoints_per_patch']:.1f} "
                  f"| {cpu(mine):.0f} | {cpu(cv):.0f} "
                  f"| {cpu(cv) / cpu(mine):.2f} "
                  f"| {describe(mine)} | {describe(cv)} | {describe_ratio(mine, cv)} |")
    with open(out_path + ".tmp", "w") as f:
        json.dump(report, f, indent=2)
    import os
    os.replace(out_path + ".tmp", out_path)


if __name__ == "__main__":
    main()

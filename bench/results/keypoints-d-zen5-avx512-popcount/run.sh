#!/usr/bin/env bash
# ORB (and SIFT) side by side on split D's full test set, one thread each: the matching
# before the AVX-512 popcount (BEFORE: a keypoints_bench of the parent commit), with it
# (AFTER: this commit's), and OpenCV 4.14 (pip, bench/keypoints_opencv.py); three rounds,
# the session's background training paused (kill -STOP) for them.
# Usage: run.sh PAIRS_DIR BEFORE_BENCH AFTER_BENCH
set -u
p=$1; before=$2; after=$3
out=bench/results/keypoints-d-zen5-avx512-popcount
echo "start $(date -u +%T) $(uptime)"
lscpu | grep "Model name"; grep -m1 "cpu family" /proc/cpuinfo; grep -m1 "^model" /proc/cpuinfo; uname -r
for round in 1 2 3; do
  RAYON_NUM_THREADS=1 $before $p/val.pairs $p/test.pairs $out/before-$round.json --methods sift,orb --thresholds sift=0.0035,orb=10 > $out/before-$round.log 2>&1
  RAYON_NUM_THREADS=1 $after $p/val.pairs $p/test.pairs $out/after-$round.json --methods sift,orb --thresholds sift=0.0035,orb=10 > $out/after-$round.log 2>&1
  bench/.venv/bin/python bench/keypoints_opencv.py $out/opencv-$round.json $out/after-$round.json > $out/opencv-$round.log 2>&1
  echo "round $round done $(date -u +%T) $(uptime)"
done
echo "end $(date -u +%T) $(uptime)"

#!/usr/bin/env bash
# SIFT and ORB side by side on split D's full test set, one thread each: kornia's ORB
# (commit 0dfaae5's bench binary, our SIFT already), ours (commit 4a2ad5f: SIFT and ORB
# written here), OpenCV 4.14 (pip); three rounds, nothing else running.
set -u
cd /work/main
out=bench/results/keypoints-d-7-zen3-own-orb
p=/tmp/pairs/d
echo "start $(date -u +%T) $(uptime)"
lscpu | grep "Model name"; grep -m1 "cpu family" /proc/cpuinfo; grep -m1 "^model" /proc/cpuinfo; uname -r
for round in 1 2 3; do
  /tmp/kp_bench_kornia $p/val.pairs $p/test.pairs $out/kornia-$round.json --methods orb --thresholds orb=10 > $out/kornia-$round.log 2>&1
  /tmp/kp_bench_4a2ad5f $p/val.pairs $p/test.pairs $out/ours-$round.json --methods sift,orb --thresholds sift=0.0035,orb=10 > $out/ours-$round.log 2>&1
  bench/.venv/bin/python bench/keypoints_opencv.py $out/opencv-$round.json $out/ours-$round.json > $out/opencv-$round.log 2>&1
  echo "round $round done $(date -u +%T) $(uptime)"
done
echo "end $(date -u +%T)"

#!/usr/bin/env bash
# SIFT side by side on split D's full test set, one thread each: kornia's (commit
# 91968f7's bench), ours, OpenCV 4.14 (pip); three rounds; the experiment's processes paused meanwhile.
set -u
cd /work/main
pids=$(pgrep -f "/tmp/exp9/sonarmatch" | tr '\n' ' ')
[ -n "$pids" ] && kill -STOP $pids
sleep 20
echo "start $(date -u +%T) $(uptime) paused: $pids"
lscpu | grep "Model name"; uname -r
p=/tmp/exp6/pairs/d
for round in 1 2 3; do
  /tmp/kp_bench_old $p/val.pairs $p/test.pairs /tmp/kpq2/kornia-$round.json --methods sift --thresholds sift=0.0035 > /tmp/kpq2/kornia-$round.log 2>&1
  /tmp/kp_bench_new10 $p/val.pairs $p/test.pairs /tmp/kpq2/ours-$round.json --methods sift --thresholds sift=0.0035 > /tmp/kpq2/ours-$round.log 2>&1
  bench/.venv/bin/python bench/keypoints_opencv.py /tmp/kpq2/opencv-$round.json /tmp/kpq2/ours-$round.json > /tmp/kpq2/opencv-$round.log 2>&1
  echo "round $round done $(date -u +%T) $(uptime)"
done
[ -n "$pids" ] && kill -CONT $pids
echo "end $(date -u +%T)"

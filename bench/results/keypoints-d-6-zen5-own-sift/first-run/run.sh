#!/usr/bin/env bash
# SIFT side by side on split D's full test set, one thread each: kornia's (commit
# 91968f7's bench), ours, OpenCV 4.14 (pip); two rounds; the training paused meanwhile.
set -u
cd /work/main
pids=$(pgrep -f "sonarmatch train" | tr '\n' ' ')
[ -n "$pids" ] && kill -STOP $pids
sleep 20
echo "start $(date -u +%T) $(uptime) paused: $pids"
lscpu | grep "Model name"; uname -r
p=/tmp/exp6/pairs/d
for round in 1 2; do
  /tmp/kp_bench_old $p/val.pairs $p/test.pairs /tmp/kpq/kornia-$round.json --methods sift --thresholds sift=0.0035 > /tmp/kpq/kornia-$round.log 2>&1
  /tmp/kp_bench_new9 $p/val.pairs $p/test.pairs /tmp/kpq/ours-$round.json --methods sift --thresholds sift=0.0035 > /tmp/kpq/ours-$round.log 2>&1
  bench/.venv/bin/python bench/keypoints_opencv.py /tmp/kpq/opencv-$round.json /tmp/kpq/ours-$round.json > /tmp/kpq/opencv-$round.log 2>&1
  echo "round $round done $(date -u +%T) $(uptime)"
done
[ -n "$pids" ] && kill -CONT $pids
echo "end $(date -u +%T)"

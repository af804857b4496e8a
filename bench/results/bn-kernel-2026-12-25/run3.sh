#!/usr/bin/env bash
# After run2.sh: the learning rate and the batch of `--model best` (batch normalisation
# is said to tolerate higher rates): Adam at 2e-3 and at 5e-4 instead of 1e-3, and batches
# of 64 (twice the steps), seeds 7-9 each.
# Usage: run3.sh PAIRS_DIR WORK_DIR BINARY
set -eu
P=$1; W=$2; SM=$3
here=$(cd "$(dirname "$0")/../.." && pwd)
"$here/train-seeds.sh" "$P" "$W" bnk-lr2e-3 "$SM" "7 8 9" --model best --lr 0.002
"$here/train-seeds.sh" "$P" "$W" bnk-lr5e-4 "$SM" "7 8 9" --model best --lr 0.0005
"$here/train-seeds.sh" "$P" "$W" bnk-b64 "$SM" "7 8 9" --model best --batch 64

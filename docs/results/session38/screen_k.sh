#!/usr/bin/env bash
# Session 38: actions per call K for `LS` step 8000 (measured per model; K = 4 was chosen for
# session 13's model in session 15): seed 5000, 50 trials per task, f16, zero noise, one lane
# (beside a training run); results in runs/s19/eval-LS8000K<K>-TASK-5000.{txt,json}.
# Usage: screen_k.sh [K ...]   (default: 8 2)
set -euo pipefail
cd "$(dirname "$0")/../../.."
for K in ${@:-8 2}; do
  for TASK in CoverAndStack PickPlaceTwice SwapCubes; do
    [ -f runs/s19/eval-LS8000K$K-$TASK-5000.json ] || SERVE_FLAGS="--actions-per-call $K --noise-scale 0" \
      docs/results/session19/evaldir.sh LS8000K$K-$TASK runs/s34/LS-f16/step-8000 51391 5000 $TASK > /dev/null
  done
  python3 docs/results/session36/summary.py LS8000K:$K
done

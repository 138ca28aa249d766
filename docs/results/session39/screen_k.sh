#!/usr/bin/env bash
# Session 39: actions per call K for the built-in model's weights (`LSM` step 8000, f16; shipped
# with K = 4, the value session 15 chose for session 13's model): seed 5000, 50 trials per task,
# zero noise, as every candidate; one lane (beside a training run); results in
# runs/s19/eval-LSM8000K<K>-TASK-5000.{txt,json}, table by session36/summary.py LSM8000K:<K>.
# Usage: screen_k.sh [K ...]   (default: 2 8)
set -euo pipefail
cd "$(dirname "$0")/../../.."
CK=runs/s38/LSM-f16/step-8000
for K in ${@:-2 8}; do
  for TASK in CoverAndStack PickPlaceTwice SwapCubes; do
    [ -f runs/s19/eval-LSM8000K$K-$TASK-5000.json ] || SERVE_FLAGS="--actions-per-call $K --noise-scale 0" \
      docs/results/session19/evaldir.sh LSM8000K$K-$TASK $CK 51391 5000 $TASK > /dev/null
  done
  python3 docs/results/session36/summary.py LSM8000K:$K
done

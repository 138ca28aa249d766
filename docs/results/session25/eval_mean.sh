#!/usr/bin/env bash
# usage: eval_mean.sh NAME F16_DIR SEED PORT: the mean of M (session 13's step 10000, f16,
# runs/s19/model-d621e2a, the first half of the built-in model) and F16_DIR, the memory probe
# left out (average_checkpoints.py --drop memory_probe.), served as M is (K = 4, zero noise),
# 50 trials per task; results in runs/s19/eval-MNAME-SEED.{txt,json}.
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
NAME=$1 F16=$2 SEED=$3 PORT=$4 MEAN=runs/s25/M$1
[ -d $MEAN ] || python docs/results/average_checkpoints.py runs/s19/model-d621e2a $F16 $MEAN --drop memory_probe.
SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" exec docs/results/session19/evaldir.sh M$NAME $MEAN $PORT $SEED

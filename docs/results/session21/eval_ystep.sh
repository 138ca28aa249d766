#!/usr/bin/env bash
# usage: eval_ystep.sh SEED PORT STEP [STEP…]: Y's checkpoints alone (f16, K = 4, noise 0), side by
# side, 50 trials per task each (session 19's evaldir.sh; results in runs/s19/eval-Y-STEP-SEED.txt)
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
SEED=$1 PORT=$2
shift 2
export SERVE_FLAGS="--actions-per-call 4 --noise-scale 0"
for STEP in "$@"; do
  Y=runs/s21/Y-f16/step-$STEP
  [ -d $Y ] || target/release/hamlet model convert runs/s21/Y/step-$(printf %06d $STEP) --out $Y --dtype f16 > /dev/null
  docs/results/session19/evaldir.sh Y-$STEP $Y $PORT $SEED &
  PORT=$((PORT + 10))
done
wait

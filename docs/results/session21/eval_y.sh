#!/usr/bin/env bash
# usage: eval_y.sh STEP SEED PORT_A PORT_B: Y's step-STEP checkpoint (f16, K = 4, noise 0) alone,
# and its mean with X step 10000 (session 20), side by side, 50 trials per task each
# (session 19's evaldir.sh; results in runs/s19/eval-NAME-SEED.txt)
set -euo pipefail
HERE=$(dirname "$0")
cd "$HERE/../../.." && . .venv/bin/activate
STEP=$1 SEED=$2
Y=runs/s21/Y-f16/step-$STEP XY=runs/s21/XY$STEP
[ -d $Y ] || target/release/hamlet model convert runs/s21/Y/step-$(printf %06d $STEP) --out $Y --dtype f16 > /dev/null
[ -d $XY ] || python docs/results/average_checkpoints.py runs/s20/X-f16/step-10000 $Y $XY > /dev/null
export SERVE_FLAGS="--actions-per-call 4 --noise-scale 0"
docs/results/session19/evaldir.sh Y-$STEP $Y $3 $SEED &
docs/results/session19/evaldir.sh XY$STEP $XY $4 $SEED &
wait

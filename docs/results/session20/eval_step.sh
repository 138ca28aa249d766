#!/usr/bin/env bash
# usage: eval_step.sh STEP SEED PORT_A PORT_B: X's step-STEP checkpoint (f16, K = 4, noise 0) alone,
# and its mean with M (session 13's run, commit d621e2a) served with M's settings, side by side,
# 50 trials per task each (session 19's evaldir.sh; results in runs/s19/eval-NAME-SEED.txt)
set -euo pipefail
HERE=$(dirname "$0")
cd "$HERE/../../.." && . .venv/bin/activate
STEP=$1 SEED=$2
X=runs/s20/X-f16/step-$STEP MX=runs/s20/MX$STEP
[ -d $X ] || target/release/hamlet model convert runs/s20/X/step-$(printf %06d $STEP) --out $X --dtype f16 > /dev/null
[ -d $MX ] || python docs/results/average_checkpoints.py runs/s19/model-d621e2a $X $MX > /dev/null
SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh X-$STEP $X $3 $SEED &
docs/results/session19/evaldir.sh MX$STEP $MX $4 $SEED &
wait

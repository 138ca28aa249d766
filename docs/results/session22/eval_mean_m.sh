#!/usr/bin/env bash
# usage: eval_mean_m.sh RUN STEP SEED PORT: the mean of M (session 13's step 10000, f16) and the
# run RUN's step-STEP checkpoint (runs/s21/RUN, converted to f16), served as M is (K = 4, zero
# noise), 50 trials per task (session 19's evaldir.sh; results in runs/s19/eval-M<RUN><STEP>-SEED.txt)
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
RUN=$1 STEP=$2 SEED=$3 PORT=$4
SRC=runs/s21/$RUN; [ -d $SRC ] || SRC=runs/s22/$RUN
F16=runs/s22/$RUN-f16/step-$STEP MEAN=runs/s22/M$RUN$STEP
[ -d $F16 ] || target/release/hamlet model convert $SRC/step-$(printf %06d $STEP) --out $F16 --dtype f16 > /dev/null
[ -d $MEAN ] || python docs/results/average_checkpoints.py runs/s19/model-d621e2a $F16 $MEAN > /dev/null
SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" exec docs/results/session19/evaldir.sh M$RUN$STEP $MEAN $PORT $SEED

#!/usr/bin/env bash
# usage: eval_step.sh RUN STEP SEED PORT: the run RUN's step-STEP checkpoint alone (runs/s21/RUN or
# runs/s22/RUN, converted to f16), K = 4, zero noise, 50 trials per task (session 19's evaldir.sh;
# results in runs/s19/eval-RUN-STEP-SEED.txt)
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
RUN=$1 STEP=$2 SEED=$3 PORT=$4
SRC=runs/s21/$RUN; [ -d $SRC ] || SRC=runs/s22/$RUN
F16=runs/s22/$RUN-f16/step-$STEP
[ -d $F16 ] || target/release/hamlet model convert $SRC/step-$(printf %06d $STEP) --out $F16 --dtype f16 > /dev/null
SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" exec docs/results/session19/evaldir.sh $RUN-$STEP $F16 $PORT $SEED

#!/usr/bin/env bash
# usage: eval_f16.sh RUN RUN_DIR STEP PORT SEED [TASKS]: the run's checkpoint at STEP converted to
# f16 (as the built-in model ships) and served at K = 4 with zero start noise (the built-in
# model's settings), 50 trials per task (session19/evaldir.sh); results in
# runs/s19/eval-RUN<STEP>[-TASKS]-SEED.{txt,json}.
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUN=$1 DIR=$2 STEP=$3 PORT=$4 SEED=$5 TASKS=${6:-all}
F16=$DIR-f16/step-$STEP
[ -f "$F16/model.safetensors" ] || target/release/hamlet model convert "$DIR/step-$(printf %06d "$STEP")" --out "$F16" --dtype f16
NAME=$RUN$STEP; [ "$TASKS" = all ] || NAME=$NAME-${TASKS//,/+}
SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh "$NAME" "$F16" "$PORT" "$SEED" "$TASKS"

#!/usr/bin/env bash
# Session 38: a run's checkpoints screened on seed 5000 as they appear (50 trials per task, f16,
# K = 4, zero noise, as every candidate; LANES evaluations side by side, default 1 beside
# training); a finished evaluation is skipped.
# Usage: [LANES=N] screen_run.sh RUN RUN_DIR PORT STEP...
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
RUN=$1 DIR=$2 PORT=$3; shift 3
for STEP in "$@"; do
  CK=$DIR/step-$(printf %06d $STEP)
  until [ -f "$CK/model.safetensors" ] && [ -f "$CK/config.json" ]; do sleep 20; done
  sleep 20  # let the writer finish the directory
  F16=$DIR-f16/step-$STEP  # converted once here, not by each lane
  [ -f "$F16/model.safetensors" ] || target/release/hamlet model convert "$CK" --out "$F16" --dtype f16 > /dev/null
  printf '%s\n' "CoverAndStack $PORT" "PickPlaceTwice $((PORT + 1))" "SwapCubes $((PORT + 2))" | \
    RUN=$RUN DIR=$DIR STEP=$STEP xargs -P "${LANES:-1}" -L 1 bash -c \
    '[ -f runs/s19/eval-$RUN$STEP-$0-5000.json ] || docs/results/session24/eval_f16.sh $RUN $DIR $STEP "$1" 5000 "$0" > /dev/null'
  python3 docs/results/session36/summary.py $RUN:$STEP
done

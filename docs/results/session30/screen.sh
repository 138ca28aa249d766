#!/usr/bin/env bash
# Screen a run's checkpoints as they appear, one lane: each STEP on seed 5000, the three
# averaged tasks, served like the built-in model (session24/eval_f16.sh). Rule fixed before any
# result (session 29's): a checkpoint at 49.0 or more goes on to seeds 9000 and 13000.
# Usage: screen.sh RUN RUN_DIR PORT STEP…   (e.g. screen.sh Q runs/s30/Q 51300 1000 2000 3000 4000)
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUN=$1 DIR=$2 PORT=$3; shift 3
for STEP in "$@"; do
  CK=$DIR/step-$(printf %06d "$STEP")
  until [ -f "$CK/model.safetensors" ] && [ -f "$CK/config.json" ]; do sleep 30; done
  sleep 20  # let the writer finish the directory
  docs/results/session24/eval_f16.sh "$RUN" "$DIR" "$STEP" "$PORT" 5000 PickPlaceTwice,CoverAndStack,SwapCubes
  echo "$RUN $STEP: $(tail -n 6 runs/s19/eval-$RUN$STEP-PickPlaceTwice+CoverAndStack+SwapCubes-5000.txt | sed -n 3p)"
done

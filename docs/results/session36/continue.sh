#!/usr/bin/env bash
# Session 36's last runs: `LS` continued to the end of its 12,000-step schedule (started as
# `INIT=runs/s34/HS/step-010000 docs/results/session28/trainL.sh runs/s34/LS --resume`), and
# its steps 10000 and 12000 screened as chain.sh screened steps 6000 / 8000 (seed 5000, one
# evaluation per checkpoint and task, two at a time), each as soon as it is written.
# Usage: continue.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
PORT=51370
for STEP in 10000 12000; do
  CK=runs/s34/LS/step-$(printf %06d "$STEP")
  until [ -f "$CK/model.safetensors" ] && [ -f "$CK/trainer_state.json" ]; do sleep 20; done
  sleep 10
  [ -f "runs/s34/LS-f16/step-$STEP/model.safetensors" ] || target/release/hamlet model convert \
    "$CK" --out "runs/s34/LS-f16/step-$STEP" --dtype f16
  for TASK in CoverAndStack PickPlaceTwice SwapCubes; do
    echo "LS runs/s34/LS $STEP $PORT 5000 $TASK"; PORT=$((PORT + 1))
  done | xargs -P 2 -L 1 bash -c \
    '[ -f runs/s19/eval-$0$2-$5-$4.json ] || docs/results/session24/eval_f16.sh "$0" "$1" "$2" "$3" "$4" "$5" > /dev/null'
done
python3 docs/results/session36/summary.py LS:6000 LS:8000 LS:10000 LS:12000

#!/usr/bin/env bash
# LT's steps 6000 and 8000 screened on seed 5000 as they appear (two lanes per checkpoint,
# served f16 at K = 4 with zero noise as the built-in model); a finished evaluation is skipped.
# Usage: screen_lt.sh   (beside then.sh or chain.sh, which train LT)
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
for STEP in 6000 8000; do
  CK=runs/s37/LT/step-$(printf %06d $STEP)
  until [ -f "$CK/model.safetensors" ] && [ -f "$CK/config.json" ]; do sleep 20; done
  sleep 20  # let the writer finish the directory
  F16=runs/s37/LT-f16/step-$STEP
  [ -f "$F16/model.safetensors" ] || target/release/hamlet model convert "$CK" --out "$F16" --dtype f16
  printf '%s\n' "CoverAndStack 5138${STEP:0:1}" "PickPlaceTwice 5139${STEP:0:1}" "SwapCubes 5140${STEP:0:1}" | STEP=$STEP xargs -P 2 -L 1 bash -c \
    '[ -f runs/s19/eval-LT$STEP-$0-5000.json ] || docs/results/session24/eval_f16.sh LT runs/s37/LT $STEP "$1" 5000 "$0" > /dev/null'
  python3 docs/results/session36/summary.py LT:$STEP
done

#!/usr/bin/env bash
# Session 39: `LSMD` = the built-in model's weights (`LSM` step 8000, full precision) trained on
# for a third, short schedule (4000 steps, lr 3e-5, warm-up 5 %, cosine; LS's loss and flags) on
# LSM's data plus the fourth DAgger round driven by those weights (dagger_r4.sh), each frame once.
# The question: do the states the shipped policy itself visits (its missed stacks, wrong targets)
# labelled by the expert lift it, where training LS on past step 8000 with the same data did not?
# Usage: [THREADS=N] trainLSMD.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
[ -f runs/data/s39/r4/.done ] || { echo "needs the fourth DAgger round: docs/results/session39/dagger_r4.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} \
  runs/data/s39/r4/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} | paste -sd,)
INIT=runs/s38/LSM/step-008000 DATA="$DATA" STEPS=4000 LR=3e-5 EVERY=1000 \
  exec docs/results/session28/trainL.sh runs/s39/LSMD "$@"

#!/usr/bin/env bash
# Session 40: `LSH` = the built-in model's command (`LSM`, session38/trainLSM.sh: HS step 10000
# + the second schedule, seed 29, stopped at step 8000, Z's data + the grasp-miss sets) with
# `--hold-dims 0,1,2`: in the action rows past an episode's end the x, y, z rates are 0 (hold
# still) instead of the last step repeated. The recorder stops at the success step, whose
# action still moves at full speed toward the ready pose, so `LSM`'s targets for the last
# frames of Pick-and-Place say "go on past the ready pose"; ready_approach.py found the built-in
# model passing 0.03-0.06 from it and going on to a third transfer. Same seed and data as
# `LSM`: the batches and the noise are `LSM`'s, only those padded rows differ.
# Usage: [THREADS=N] trainLSH.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} | paste -sd,)
INIT=runs/s34/HS/step-010000 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s40/LSH --stop-at 8000 --hold-dims 0,1,2 "$@"

#!/usr/bin/env bash
# Session 38: `LSM` = `LS`'s command (session 36: HS step 10000 + session 28's second schedule,
# seed 29, stopped at step 8000 of 12000) with the grasp-miss recovery sets of record_gm.sh added
# to Z's data, each frame once. Usage: [THREADS=N] trainLSM.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} | paste -sd,)
INIT=runs/s34/HS/step-010000 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s38/LSM --stop-at 8000 "$@"

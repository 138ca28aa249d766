#!/usr/bin/env bash
# Session 41: a third training seed of the built-in model's command (`LSM`, session38/trainLSM.sh,
# seed 29; `LSM2`, session39/trainLSM2.sh, seed 30) with seed 31. `LSS` (session 40's trainLSS.sh)
# scored 44.7 on seed 5000 against `LSM`'s 52.7 and `LSM2`'s 20.7: how far apart do draws of one
# recipe land? Usage: [THREADS=N] trainLSM3.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} | paste -sd,)
INIT=runs/s34/HS/step-010000 SEED=31 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s41/LSM3 --stop-at 8000 "$@"

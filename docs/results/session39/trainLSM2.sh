#!/usr/bin/env bash
# Session 39: `LSM2` = session 38's `LSM` (LS's command plus the grasp-miss recovery sets) with
# training seed 30 instead of 29, the only change: does the recovery sets' gain (LSM 52.7 against
# LS 47.3 on seed 5000) survive a second draw, where LS's own second seed (LS2) fell to 26.0?
# Usage: [THREADS=N] trainLSM2.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} | paste -sd,)
SEED=30 INIT=runs/s34/HS/step-010000 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s39/LSM2 --stop-at 8000 "$@"

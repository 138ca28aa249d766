#!/usr/bin/env bash
# Session 40: `LS24` = the built-in model's command (`LSM`, session38/trainLSM.sh: HS step 10000
# + the second schedule, seed 29, stopped at step 8000, Z's data + the grasp-miss sets) with the
# history entries 24 steps apart instead of the action horizon's 16 (`--history-stride 24`): the
# eight-entry window reaches 168 steps back instead of 112. The question (session 39's Twice
# traces): does the built-in model overcount after the second transfer because its window has
# lost the first one (first release at steps 63-78, the turn back at 186-221)?
# Usage: [THREADS=N] trainLS24.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} | paste -sd,)
INIT=runs/s34/HS/step-010000 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s40/LS24 --stop-at 8000 --history-stride 24 "$@"

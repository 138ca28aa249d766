#!/usr/bin/env bash
# Session 40 (started at the session's end, unmeasured): `LSS` = the built-in model's command
# (`LSM`, session38/trainLSM.sh: HS step 10000 + the second schedule, seed 29, stopped at step
# 8000, Z's data + the grasp-miss sets) with the Pick-and-Place sets that arrive at the ready
# pose (record_settle.sh: 16 steps past success, onto the exact pose and still) added, each
# frame once. The question (ready_approach.py): does a policy that has seen the gripper at the
# pose stop missing the task's 0.03 circle on its way back? Their last action is a hold, so
# the padding past their end holds without --hold-dims; the older sets still end moving.
# Usage: [THREADS=N] trainLSS.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
[ -f runs/data/s40/settle/.done ] || { echo "needs the settled sets: docs/results/session40/record_settle.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} \
  runs/data/s40/settle/{PickPlaceTwice,PickPlaceThrice} | paste -sd,)
INIT=runs/s34/HS/step-010000 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s40/LSS --stop-at 8000 "$@"

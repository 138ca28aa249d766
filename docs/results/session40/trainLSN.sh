#!/usr/bin/env bash
# Session 40: `LSN` = the built-in model's command (`LSM`, session38/trainLSM.sh: HS step 10000
# + the second schedule, seed 29, stopped at step 8000, Z's data + the grasp-miss sets) without
# any Pick-and-Place Thrice set. The question (session 39's Twice traces): does the built-in
# model overcount after Twice's second transfer because the Thrice demonstrations, which go on
# to a third transfer from the same states and differ only by an instruction the model does
# not read (instruction_swap.sh), pull it there? Thrice is then reported as what it becomes.
# Usage: [THREADS=N] trainLSN.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -f runs/data/s38/gm/.done ] || { echo "needs the grasp-miss sets: docs/results/session38/record_gm.sh" >&2; exit 1; }
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes} | grep -v PickPlaceThrice | paste -sd,)
INIT=runs/s34/HS/step-010000 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s40/LSN --stop-at 8000 "$@"

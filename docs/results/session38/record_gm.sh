#!/usr/bin/env bash
# Session 38: grasp-miss recovery sets for the second schedule. `LS` step 8000 closes a median
# 0.026 from the cup (GRASP_TOL 0.025) and, after a close on nothing, does not try again (11 of
# 50 Cover-and-Stack episodes never grasp a cup; trace_cover.sh). Z's data (the built-in model's
# and LS's) has no recovery from a missed grasp: `--miss-rate 1` makes the expert miss every
# grasp once, 0.035–0.065 from the object, and records only its recovery (open, go back, grasp);
# `--action-noise 0.5` as the place-miss sets. Two lanes, runs/data/s38/gm/TASK.
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s38/gm
rec() { python -m hamlet_sim.record --quiet --overwrite --action-noise 0.5 --miss-rate 1 "$@"; }
( rec --task CoverAndStack --episodes 400 --seed 360000 --out $D/CoverAndStack
  echo lane1 done $(date) ) &
( rec --task PickPlaceTwice --episodes 200 --seed 361000 --out $D/PickPlaceTwice
  rec --task SwapCubes --episodes 200 --seed 362000 --out $D/SwapCubes
  rec --task PickPlaceThrice --episodes 100 --seed 363000 --out $D/PickPlaceThrice
  echo lane2 done $(date) ) &
wait
touch $D/.done

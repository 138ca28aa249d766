#!/usr/bin/env bash
# Session 53: the built-in model's five Cover-and-Stack sets (clean, noisy: session23/demos.sh;
# grasp-miss: session38/record_gm.sh; place-miss a and b: session19/record_pm.sh), recorded again
# by the same commands and seeds with --standoff 0.15: each cup's carry stops 0.15 short of its
# place, where the cube (or the covering cup) is still in view beside the carried cup in both
# cameras, waits 2–4 steps, and then makes the last move. The stand-off has its own random
# stream, so every other draw of an episode (layout, speeds, waypoints, waits, noise, misses) is
# the same. Two lanes, ~20 min.
# Output: $OUT/{clean,noisy,gm}/CoverAndStack, $OUT/pm/{a,b}; marker $OUT/.done. OUT defaults to
# runs/data/s53/so2. The first recording, runs/data/s53/so (FTs, FTsH), was made by commit
# e4abac7's expert, which left the stand-off out of a carry whose transit waypoint lay within
# 0.15 of the place (5 of 12 first carries from seed 9000); `git checkout e4abac7 --
# clients/python` and OUT=runs/data/s53/so record it again. WAIT (default 2) is --standoff-wait:
# the wait is WAIT to WAIT+2 steps (session 53's so3: WAIT=10 OUT=runs/data/s53/so3).
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=${OUT:-runs/data/s53/so2}
rec() { python -m hamlet_sim.record --quiet --overwrite --task CoverAndStack --standoff 0.15 --standoff-wait ${WAIT:-2} "$@"; }
mkdir -p $D
( rec --episodes 50 --seed 1000 --out $D/clean/CoverAndStack
  rec --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/CoverAndStack
  rec --episodes 400 --seed 360000 --action-noise 0.5 --miss-rate 1 --out $D/gm/CoverAndStack ) & A=$!
( rec --episodes 400 --seed 320000 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/a
  rec --episodes 400 --seed 320400 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/b ) & B=$!
wait $A && wait $B
touch $D/.done
echo stand-off sets done $(date)

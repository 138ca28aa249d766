#!/usr/bin/env bash
# Session 53: the built-in model's five Cover-and-Stack sets (clean, noisy: session23/demos.sh;
# grasp-miss: session38/record_gm.sh; place-miss a and b: session19/record_pm.sh), recorded again
# by the same commands and seeds with --standoff 0.15: each cup's carry stops 0.15 short of its
# place, where the cube (or the covering cup) is still in view beside the carried cup in both
# cameras, waits 2–4 steps, and then makes the last move. The stand-off has its own random
# stream, so every other draw of an episode (layout, speeds, waypoints, waits, noise, misses) is
# the same. Two lanes, ~20 min.
# Output: runs/data/s53/so/{clean,noisy,gm}/CoverAndStack, runs/data/s53/so/pm/{a,b};
# marker runs/data/s53/so/.done
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s53/so
rec() { python -m hamlet_sim.record --quiet --overwrite --task CoverAndStack --standoff 0.15 "$@"; }
mkdir -p $D
( rec --episodes 50 --seed 1000 --out $D/clean/CoverAndStack
  rec --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/CoverAndStack
  rec --episodes 400 --seed 360000 --action-noise 0.5 --miss-rate 1 --out $D/gm/CoverAndStack ) & A=$!
( rec --episodes 400 --seed 320000 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/a
  rec --episodes 400 --seed 320400 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/b ) & B=$!
wait $A && wait $B
touch $D/.done
echo stand-off sets done $(date)

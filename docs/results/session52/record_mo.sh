#!/usr/bin/env bash
# Session 52: Cover-and-Stack demonstrations whose every grasp first descends open beside its
# cup (--miss-rate 1 --miss-open: 0.035-0.065 off, down to 0.06 below the grasp pose, fingers
# open, never closing on nothing) and then moves onto it and grasps: the state in which the
# built-in model's episodes that never grasp a cup sit (diagnostics/grasp_path.py: all 11 of
# seed 9000's arrive open 0.02-0.07 beside the cup at z 0-0.09 and stay). Action noise 0.5, as
# the grasp-miss set (session38/record_gm.sh). 400 episodes in two lanes from seed 364000.
# Output: runs/data/s52/mo/CoverAndStack-{a,b}; marker runs/data/s52/mo/.done
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s52/mo
rec() { python -m hamlet_sim.record --quiet --overwrite --task CoverAndStack --action-noise 0.5 --miss-rate 1 --miss-open "$@"; }
mkdir -p $D
rec --episodes 200 --seed 364000 --out $D/CoverAndStack-a & A=$!
rec --episodes 200 --seed 364200 --out $D/CoverAndStack-b & B=$!
wait $A && wait $B
touch $D/.done
echo miss-open sets done $(date)

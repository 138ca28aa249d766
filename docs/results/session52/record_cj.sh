#!/usr/bin/env bash
# Session 52: the built-in model's Cover-and-Stack sets that the scripted expert drives from
# start to finish (clean, noisy: session23/demos.sh; grasp-miss: session38/record_gm.sh), recorded
# again by the same commands and seeds with --cover-jitter 0.02: the covering cup goes down up
# to 0.02 per axis off the cube's centre (still covering) and the other cup is stacked on it
# there. Every other draw of an episode (layout, speeds, waypoints, waits, noise, misses) is the
# same, so each set is its old one with only the two cup places moved. The place-miss sets
# (pm/a, pm/b) are not: their recovered covers are centred by the feedback expert, and
# hamlet_sim.record refuses --cover-jitter with --place-miss-rate. Two lanes, ~10 min.
# Output: runs/data/s52/cj/{clean,noisy,gm}/CoverAndStack; marker runs/data/s52/cj/.done
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s52/cj
rec() { python -m hamlet_sim.record --quiet --overwrite --task CoverAndStack --cover-jitter 0.02 "$@"; }
mkdir -p $D
( rec --episodes 50 --seed 1000 --out $D/clean/CoverAndStack
  rec --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/CoverAndStack ) & A=$!
rec --episodes 400 --seed 360000 --action-noise 0.5 --miss-rate 1 --out $D/gm/CoverAndStack & B=$!
wait $A && wait $B
touch $D/.done
echo cover-jitter sets done $(date)

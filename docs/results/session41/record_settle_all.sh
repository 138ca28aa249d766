#!/usr/bin/env bash
# Session 41: the seeded Pick-and-Place sets of the built-in model's data recorded again with
# `--settle 16` (session 40's record_settle.sh: the expert goes on past the success step onto
# the exact ready pose and holds). Same tasks, seeds, episode counts and flags as the sets they
# stand in for (session23/demos.sh: clean, noisy, place-miss; session38/record_gm.sh: grasp-miss),
# so each episode is the old one up to its success step plus 16 settled frames. The DAgger
# rounds (r1–r3) were rollouts of past policies and cannot be re-recorded. One lane.
# Output: runs/data/s41/settle/{clean,noisy,pm,gm}/…, marker runs/data/s41/settle/.done
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s41/settle
rec() { python -m hamlet_sim.record --quiet --overwrite --settle 16 "$@"; }
for T in PickPlaceTwice PickPlaceThrice; do
  rec --task $T --episodes 50 --seed 1000 --out $D/clean/$T
  rec --task $T --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/$T
done
rec --task PickPlaceTwice --episodes 300 --seed 330000 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/PickPlaceTwice
rec --task PickPlaceThrice --episodes 150 --seed 350000 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/PickPlaceThrice-a
rec --task PickPlaceThrice --episodes 150 --seed 350150 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/PickPlaceThrice-b
rec --task PickPlaceTwice --episodes 200 --seed 361000 --action-noise 0.5 --miss-rate 1 --out $D/gm/PickPlaceTwice
rec --task PickPlaceThrice --episodes 100 --seed 363000 --action-noise 0.5 --miss-rate 1 --out $D/gm/PickPlaceThrice
touch $D/.done
echo done $(date)

#!/usr/bin/env bash
# Session 23 started on a fresh machine without runs/: the training data of runs Y and Z are
# recorded again, by the commands of session19/regen.sh (demonstrations) and the three
# record_pm.sh (place-miss sets), in two lanes side by side. Same seeds, same flags: the
# simulator is deterministic by seed, so these are the same episodes.
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s19
rec() { python -m hamlet_sim.record --quiet --overwrite "$@"; }
lane1() {
  for T in PickPlaceTwice CoverAndStack; do
    rec --task $T --episodes 50 --seed 1000 --out $D/clean/$T
    rec --task $T --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/$T
  done
  rec --task CoverAndStack --episodes 400 --seed 320000 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/a
  rec --task PickPlaceTwice --episodes 300 --seed 330000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s20/pm/PickPlaceTwice
  rec --task PickPlaceThrice --episodes 150 --seed 350000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s21/pm/PickPlaceThrice-a
  echo lane1 done $(date)
}
lane2() {
  for T in SwapCubes PickPlaceThrice; do
    rec --task $T --episodes 50 --seed 1000 --out $D/clean/$T
    rec --task $T --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/$T
  done
  rec --task CoverAndStack --episodes 400 --seed 320400 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/b
  rec --task SwapCubes --episodes 250 --seed 340000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s20/pm/SwapCubes
  rec --task PickPlaceThrice --episodes 150 --seed 350150 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s21/pm/PickPlaceThrice-b
  echo lane2 done $(date)
}
lane1 > runs/s23-demos-lane1.log 2>&1 &
lane2 > runs/s23-demos-lane2.log 2>&1 &
wait
echo demos done $(date)

#!/usr/bin/env bash
# Session 42 (a fresh machine, no runs/): the data of trainFS.sh in two lanes. Lane 1 is
# session41/record_settle_all.sh (every seeded Pick-and-Place set of the built-in model's data,
# recorded again with --settle 16). Lane 2 records the built-in model's Cover-and-Stack and
# Swap Cubes sets again, by the commands, seeds and paths of session23/demos.sh (clean, noisy,
# place-miss) and session38/record_gm.sh (grasp-miss); the simulator is deterministic by seed,
# so these are the same episodes. The DAgger rounds (session23/dagger.sh, 28 min) are not made.
# Marker: runs/data/s42/.fs-done
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s42 runs/data/s42
rec() { python -m hamlet_sim.record --quiet --overwrite "$@"; }
lane2() {
  local D=runs/data/s19
  for T in CoverAndStack SwapCubes; do
    rec --task $T --episodes 50 --seed 1000 --out $D/clean/$T
    rec --task $T --episodes 200 --seed 4000 --action-noise 0.5 --out $D/noisy/$T
  done
  rec --task CoverAndStack --episodes 400 --seed 320000 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/a
  rec --task CoverAndStack --episodes 400 --seed 320400 --action-noise 0.5 --place-miss-rate 1 --out $D/pm/b
  rec --task SwapCubes --episodes 250 --seed 340000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s20/pm/SwapCubes
  rec --task CoverAndStack --episodes 400 --seed 360000 --action-noise 0.5 --miss-rate 1 --out runs/data/s38/gm/CoverAndStack
  rec --task SwapCubes --episodes 200 --seed 362000 --action-noise 0.5 --miss-rate 1 --out runs/data/s38/gm/SwapCubes
  echo lane2 done $(date)
}
bash docs/results/session41/record_settle_all.sh > runs/s42/record-settle.log 2>&1 &
lane2 > runs/s42/record-cs.log 2>&1 &
wait
[ -f runs/data/s41/settle/.done ] && touch runs/data/s42/.fs-done
echo fs data done $(date)

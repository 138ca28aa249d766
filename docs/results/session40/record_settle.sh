#!/usr/bin/env bash
# Session 40: Pick-and-Place sets that arrive. Every demonstration so far ends on the success
# step, 0.03 short of the ready pose and still moving at full speed; `--settle 16` records 16
# more steps, the expert landing on the exact pose and holding still (one chunk's worth), so
# that states inside the task's circle and a stop at the pose are in the data. With
# `--action-noise 0.5` like the noisy and recovery sets; new seeds. One lane (beside training),
# runs/data/s40/settle/TASK. Recorded in session 40, not yet trained on.
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s40/settle
rec() { python -m hamlet_sim.record --quiet --overwrite --action-noise 0.5 --settle 16 "$@"; }
rec --task PickPlaceTwice --episodes 300 --seed 370000 --out $D/PickPlaceTwice
rec --task PickPlaceThrice --episodes 150 --seed 371000 --out $D/PickPlaceThrice
touch $D/.done

#!/usr/bin/env bash
# Pick-and-Place Twice and Swap Cubes demonstrations whose cube places start their descent short
# (--place-miss-rate 1, which session 20 extended from cups to every place), with the usual DART
# noise, side by side. Session 19's Cover-and-Stack set: docs/results/session19/record_pm.sh.
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
export PYTHONPATH=clients/python
python -m hamlet_sim.record --task PickPlaceTwice --episodes 300 --seed 330000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s20/pm/PickPlaceTwice --quiet --overwrite &
python -m hamlet_sim.record --task SwapCubes --episodes 250 --seed 340000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s20/pm/SwapCubes --quiet --overwrite &
wait
echo pm done $(date)

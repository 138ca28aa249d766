#!/usr/bin/env bash
# Pick-and-Place Thrice demonstrations whose cube places start their descent short
# (--place-miss-rate 1) with the usual DART noise: the Thrice counterpart of session 20's 300
# Twice ones, so that a policy that does not read its instruction sees both tasks' place-miss
# states equally often (session 20's "what is next" item 2).
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
export PYTHONPATH=clients/python
python -m hamlet_sim.record --task PickPlaceThrice --episodes 150 --seed 350000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s21/pm/PickPlaceThrice-a --quiet --overwrite &
python -m hamlet_sim.record --task PickPlaceThrice --episodes 150 --seed 350150 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s21/pm/PickPlaceThrice-b --quiet --overwrite &
wait
echo pm done $(date)

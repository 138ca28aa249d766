#!/usr/bin/env bash
# Cover-and-Stack demonstrations whose cup places start their descent short (--place-miss-rate 1),
# with the usual DART noise: two halves of 400 episodes side by side.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
export PYTHONPATH=clients/python
python -m hamlet_sim.record --task CoverAndStack --episodes 400 --seed 320000 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s19/pm/a --quiet --overwrite &
python -m hamlet_sim.record --task CoverAndStack --episodes 400 --seed 320400 --action-noise 0.5 --place-miss-rate 1 --out runs/data/s19/pm/b --quiet --overwrite &
wait
echo pm done $(date)

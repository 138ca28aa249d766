#!/usr/bin/env bash
# Cover-and-Stack demonstrations with straight transits (--waypoint-offset 0): 400 clean
# (seeds 400000…) and 200 with --action-noise 0.5 (seeds 410000…), in runs/data/s26/.
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
D=runs/data/s26
python -m hamlet_sim.record --task CoverAndStack --episodes 400 --seed 400000 --waypoint-offset 0 --quiet --out $D/nodetour-clean &
python -m hamlet_sim.record --task CoverAndStack --episodes 200 --seed 410000 --waypoint-offset 0 --action-noise 0.5 --quiet --out $D/nodetour-noisy &
wait

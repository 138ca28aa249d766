#!/usr/bin/env bash
# Session 18: Cover-and-Stack scene data for the vision-tower comparison.
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
python -m hamlet_sim.record --task CoverAndStack --episodes 1000 --seed 300000 --action-noise 0.5 --quiet --out runs/data/s18/cover-noisy &
python -m hamlet_sim.record --task CoverAndStack --episodes 2000 --seed 310000 --first-frames 32 --quiet --out runs/data/s18/cover-approach &
wait
echo done

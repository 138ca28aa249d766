#!/usr/bin/env bash
# Session 22's candidate, M ½ + Z step 8000 ½, was lost with its machine before its
# confirmation seeds ran. This waits for the retrained Z (session21/trainZ.sh) to write step
# 8000, stops it there, and evaluates the mean on seeds 9000 and 13000 (all tasks, 50 trials)
# side by side with a reproduction check on seed 5000 (Pick-and-Place Twice only: session 22
# measured 98 (78) there; a bit-identical retraining gives the same episodes).
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
until [ -f runs/s21/Z/step-008000/trainer_state.json ]; do sleep 20; done
sleep 30  # let the checkpoint's remaining files land
pkill -f "out runs/s21/Z " || true
sleep 5
docs/results/session22/eval_mean_m.sh Z 8000 9000 50740 &
sleep 60  # the first job converts and averages; the others reuse its files
docs/results/session22/eval_mean_m.sh Z 8000 13000 50750 &
SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh MZ8000-twice runs/s22/MZ8000 50760 5000 PickPlaceTwice &
wait
echo evaluations done $(date)

#!/usr/bin/env bash
# The session's order of work, as run: when Z (session21/trainZ.sh, resumed) has written its
# step-8000 checkpoint, stop it (it resumes from there with `trainZ.sh --resume`), start Y14
# (trainY14.sh) and evaluate Z step 8000 alone and its mean with M on seed 5000, side by side.
set -euo pipefail
cd "$(dirname "$0")/../../.."
until [ -f runs/s21/Z/step-008000/trainer_state.json ]; do sleep 20; done
sleep 30  # let the checkpoint's remaining files land
pkill -f "out runs/s21/Z " || true
sleep 5
nohup docs/results/session22/trainY14.sh > runs/s22/Y14.log 2>&1 &
docs/results/session22/eval_step.sh Z 8000 5000 50720 &
docs/results/session22/eval_mean_m.sh Z 8000 5000 50730 &
wait

#!/usr/bin/env bash
# P: a local search around the built-in model. Session 28's L changes by 12-19 points of
# average full success between checkpoints 2000 steps apart (steps 6000 / 8000 / 10000: 28.0 /
# 46.0 / 27.3 on seed 5000) while step 8000 holds its 46 on two more evaluation seeds: the
# closed-loop score is a property of the weights that moves a lot with small changes. P trains
# L step 8000 on at a fifth of L's learning rate (2e-5, warm-up 5 %, cosine over 4000 steps),
# Z's data and loss, seed 32, a checkpoint every 500 steps, so its checkpoints are near
# neighbours of the built-in model to screen on one evaluation seed and confirm on two others.
# Session 29 ran: THREADS=1 docs/results/session29/trainP.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
[ -f runs/s28/L/step-008000/model.safetensors ] || { echo "needs runs/s28/L (docs/results/session28/trainL.sh runs/s28/L)" >&2; exit 1; }
INIT=runs/s28/L/step-008000 SEED=32 LR=2e-5 STEPS=4000 EVERY=500 exec docs/results/session28/trainL.sh "${1:-runs/s29/P}"

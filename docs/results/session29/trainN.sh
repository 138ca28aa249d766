#!/usr/bin/env bash
# N: the built-in model (L step 8000, session 28) trained on for L's second schedule once more
# (lr 1e-4, warm-up 5 %, cosine over 12,000 steps, Z's data and loss), seed 31, stopped at
# step 10000. Session 29 ran: THREADS=1 docs/results/session29/trainN.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
[ -f runs/s28/L/step-008000/model.safetensors ] || { echo "needs runs/s28/L (docs/results/session28/trainL.sh runs/s28/L)" >&2; exit 1; }
INIT=runs/s28/L/step-008000 SEED=31 exec docs/results/session28/trainL.sh "${1:-runs/s29/N}" --stop-at 10000

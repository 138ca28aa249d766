#!/usr/bin/env bash
# Session 43: state_sensitivity.py on a checkpoint (default: the built-in model), 50 frames per
# task from seed 6000, served as shipped (K = 4, zero noise).
# Usage: sensitivity.sh PORT NAME [CHECKPOINT_DIR]  → runs/s43/sens-NAME.txt
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session18/serve.sh
PORT=$1 NAME=$2
mkdir -p runs/s43
if [ -n "${3:-}" ]; then
  start_server "$PORT" runs/s43/serve-sens-$NAME.log --checkpoint "$3" --actions-per-call 4 --noise-scale 0
else
  start_server "$PORT" runs/s43/serve-sens-$NAME.log
fi
for T in PickPlaceTwice CoverAndStack SwapCubes; do
  python docs/results/diagnostics/state_sensitivity.py 127.0.0.1:$PORT $T 50
done > runs/s43/sens-$NAME.txt

#!/usr/bin/env bash
# Session 43: does the built-in model steer its return to the ready pose by the given state or by
# the images? ready_approach.py (session 40) with --state-offset DX,DY: the sent state is moved
# by (DX, DY) once the second transfer is done, so every episode is the same as
# runs/s41/ready-builtin.txt up to there. Served as shipped (K = 4, zero noise, f16).
# Usage: offset.sh PORT DX,DY [NAME]  → runs/s43/ready-offset-NAME.txt (NAME defaults to DX,DY)
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session18/serve.sh
PORT=$1 OFF=$2 NAME=${3:-$2}
mkdir -p runs/s43
start_server "$PORT" runs/s43/serve-offset-$NAME.log
python docs/results/diagnostics/ready_approach.py 127.0.0.1:$PORT PickPlaceTwice 50 --seed 9000 \
  --state-offset="$OFF" > runs/s43/ready-offset-$NAME.txt

#!/usr/bin/env bash
# Session 41: ready_approach.py (session 40) on a run's f16 checkpoint, served as every
# candidate (K = 4, zero noise): 50 Pick-and-Place Twice episodes from seed 9000, the seeds of
# runs/s40/ready-builtin.txt. Usage: ready.sh NAME F16_DIR PORT  → runs/s41/ready-NAME.txt
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session18/serve.sh
NAME=$1 CK=$2 PORT=$3
mkdir -p runs/s41
start_server "$PORT" runs/s41/serve-ready-$NAME.log --checkpoint "$CK" --actions-per-call 4 --noise-scale 0
python docs/results/diagnostics/ready_approach.py 127.0.0.1:$PORT PickPlaceTwice 50 --seed 9000 > runs/s41/ready-$NAME.txt

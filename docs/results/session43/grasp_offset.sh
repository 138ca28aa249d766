#!/usr/bin/env bash
# Session 43: does the built-in model steer its approach to the first object by the given state
# or by the images? first_grasp.py with --state-offset DX,DY (the sent gripper position moved by
# (DX, DY) from the first call on), 50 episodes from seed 6000, 20 calls, served as shipped.
# Usage: grasp_offset.sh PORT TASK DX,DY NAME  → runs/s43/grasp-TASK-NAME.txt
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session18/serve.sh
PORT=$1 TASK=$2 OFF=$3 NAME=$4
mkdir -p runs/s43
start_server "$PORT" runs/s43/serve-grasp-$TASK-$NAME.log
python docs/results/diagnostics/first_grasp.py 127.0.0.1:$PORT $TASK 50 --calls 20 \
  --state-offset="$OFF" > runs/s43/grasp-$TASK-$NAME.txt

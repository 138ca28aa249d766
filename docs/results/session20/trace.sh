#!/usr/bin/env bash
# usage: trace.sh TASK EPISODES SEED PORT [hamlet serve flags…]: trace_events.py --verbose on
# `hamlet serve` (the built-in model unless flags say otherwise); writes runs/s20/trace-TASK-SEED.txt
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s20 && . .venv/bin/activate
. docs/results/session18/serve.sh
TASK=$1 N=$2 SEED=$3 PORT=$4
start_server $PORT runs/s20/serve-trace-$PORT.log "${@:5}"
python docs/results/diagnostics/trace_events.py 127.0.0.1:$PORT $TASK $N --seed $SEED --verbose > runs/s20/trace-$TASK-$SEED.txt 2>&1
tail -n 15 runs/s20/trace-$TASK-$SEED.txt

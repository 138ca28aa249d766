#!/usr/bin/env bash
# first_grasp.py on Cover-and-Stack, whole chunks: usage [MODE=single_frame] grasp.sh NAME CKPT PORT [N]
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
. docs/results/session18/serve.sh
NAME=$1 CKPT=$2 PORT=$3 N=${4:-50} MODE=${MODE:-single_frame}
start_server $PORT runs/s18/serve-g-$NAME.log --checkpoint "$CKPT" --memory-mode $MODE --noise-scale 0 --actions-per-call 16
python docs/results/diagnostics/first_grasp.py 127.0.0.1:$PORT CoverAndStack $N > runs/s18/grasp-$NAME.txt 2>&1
tail -n 12 runs/s18/grasp-$NAME.txt

#!/usr/bin/env bash
# usage: grasp.sh NAME CKPT PORT [N]  — first_grasp.py on Cover-and-Stack, single-frame serving, whole chunks
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
NAME=$1 CKPT=$2 PORT=$3 N=${4:-50} MODE=${MODE:-single_frame}
target/release/hamlet serve --checkpoint "$CKPT" --memory-mode $MODE --noise-scale 0 --actions-per-call 16 \
  --listen 127.0.0.1:$PORT --metrics-listen 127.0.0.1:$((PORT+1000)) --threads 1 > runs/s18/serve-g-$NAME.log 2>&1 &
SERVER=$!
trap 'kill $SERVER' EXIT
for i in $(seq 60); do python -c "import grpc,sys; grpc.channel_ready_future(grpc.insecure_channel('127.0.0.1:$PORT')).result(timeout=1)" 2>/dev/null && break; sleep 1; done
python docs/results/diagnostics/first_grasp.py 127.0.0.1:$PORT CoverAndStack $N > runs/s18/grasp-$NAME.txt 2>&1
tail -n 12 runs/s18/grasp-$NAME.txt

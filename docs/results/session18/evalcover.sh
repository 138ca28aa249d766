#!/usr/bin/env bash
# usage: evalcover.sh NAME CKPT PORT SEED K  — Cover-and-Stack only, 50 trials, single-frame serving
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
NAME=$1 CKPT=$2 PORT=$3 SEED=$4 K=$5
target/release/hamlet serve --checkpoint "$CKPT" --memory-mode single_frame --noise-scale 0 --actions-per-call "$K" \
  --listen 127.0.0.1:$PORT --metrics-listen 127.0.0.1:$((PORT+1000)) --threads 1 > runs/s18/serve-$NAME.log 2>&1 &
SERVER=$!
trap 'kill $SERVER' EXIT
for i in $(seq 60); do python -c "import grpc,sys; grpc.channel_ready_future(grpc.insecure_channel('127.0.0.1:$PORT')).result(timeout=1)" 2>/dev/null && break; sleep 1; done
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task CoverAndStack --trials 50 --seed "$SEED" --json runs/s18/$NAME-$SEED-K$K.json > runs/s18/$NAME-$SEED-K$K.txt 2>&1
cat runs/s18/$NAME-$SEED-K$K.txt | tail -n 8

#!/usr/bin/env bash
# the built-in model, served with no flags (K = 4), cover_place.py on 50 episodes from seed 9000
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
PORT=${PORT:-52700}
target/release/hamlet serve --listen 127.0.0.1:$PORT --metrics-listen 127.0.0.1:$((PORT+1000)) --threads 1 "$@" > runs/s18/serve-cp.log 2>&1 &
SERVER=$!
trap 'kill $SERVER' EXIT
for i in $(seq 60); do python -c "import grpc; grpc.channel_ready_future(grpc.insecure_channel('127.0.0.1:$PORT')).result(timeout=1)" 2>/dev/null && break; sleep 1; done
python docs/results/diagnostics/cover_place.py 127.0.0.1:$PORT ${N:-50} --seed 9000

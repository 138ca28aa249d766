#!/usr/bin/env bash
# usage: evalcover.sh NAME CKPT PORT SEED K  — Cover-and-Stack only, 50 trials, single-frame serving
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
. docs/results/session18/serve.sh
NAME=$1 CKPT=$2 PORT=$3 SEED=$4 K=$5
start_server $PORT runs/s18/serve-$NAME.log --checkpoint "$CKPT" --memory-mode single_frame --noise-scale 0 --actions-per-call "$K"
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task CoverAndStack --trials 50 --seed "$SEED" --json runs/s18/$NAME-$SEED-K$K.json > runs/s18/$NAME-$SEED-K$K.txt 2>&1
tail -n 8 runs/s18/$NAME-$SEED-K$K.txt

#!/usr/bin/env bash
# usage: evaldir.sh NAME CKPT_DIR PORT SEED [TASKS]: a checkpoint served with its own settings, 50 trials per task
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
NAME=$1 CKPT=$2 PORT=$3 SEED=$4 TASKS=${5:-all}
start_server $PORT runs/s19/serve-$NAME-$SEED.log --checkpoint $CKPT
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task $TASKS --trials 50 --seed $SEED --no-progress --json runs/s19/eval-$NAME-$SEED.json > runs/s19/eval-$NAME-$SEED.txt 2>&1
tail -n 8 runs/s19/eval-$NAME-$SEED.txt

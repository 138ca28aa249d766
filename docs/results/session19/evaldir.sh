#!/usr/bin/env bash
# usage: [SERVE_FLAGS=…] evaldir.sh NAME CKPT_DIR PORT SEED [TASKS]: a checkpoint served with its
# own settings (or SERVE_FLAGS added), 50 trials per task; writes runs/s19/eval-NAME-SEED.{txt,json}
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
NAME=$1 CKPT=$2 PORT=$3 SEED=$4 TASKS=${5:-all}
start_server $PORT runs/s19/serve-$NAME-$SEED.log --checkpoint $CKPT ${SERVE_FLAGS:-}
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task $TASKS --trials 50 --seed $SEED --no-progress --json runs/s19/eval-$NAME-$SEED.json > runs/s19/eval-$NAME-$SEED.txt 2>&1
tail -n 8 runs/s19/eval-$NAME-$SEED.txt

#!/usr/bin/env bash
# usage: evalck.sh RUN STEP PORT SEED [TASKS]: RUN's step-STEP checkpoint in f16, served 4 actions
# per call with zero start noise (the built-in model's settings), 50 trials per task.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
RUN=$1 STEP=$2 PORT=$3 SEED=$4 TASKS=${5:-all}
SRC=runs/s19/$RUN/step-$(printf %06d $STEP) DST=runs/s19/$RUN-f16/step-$STEP
[ -d $DST ] || target/release/hamlet model convert $SRC --out $DST --dtype f16 > /dev/null
start_server $PORT runs/s19/serve-$RUN-$STEP-$SEED.log --checkpoint $DST --actions-per-call 4 --noise-scale 0
python -m hamlet_client.eval --server 127.0.0.1:$PORT --task $TASKS --trials 50 --seed $SEED --no-progress --json runs/s19/eval-$RUN-$STEP-$SEED.json > runs/s19/eval-$RUN-$STEP-$SEED.txt 2>&1
tail -n 8 runs/s19/eval-$RUN-$STEP-$SEED.txt

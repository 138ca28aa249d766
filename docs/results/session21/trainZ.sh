#!/usr/bin/env bash
# Z: Y's command (trainY.sh) with the flow-matching loss weighted towards the four actions a
# server at --actions-per-call 4 executes (--lead-weight 4:3: they weigh 3 times the other 12),
# the same seed (23), so that the weighting is the only difference. The first run with the new flag.
# OUT=DIR writes the run elsewhere (session 23's determinism checks); extra arguments are passed on.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s21
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* runs/data/s21/pm/* | paste -sd,)
exec target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA \
  --out "${OUT:-runs/s21/Z}" --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
  --cache-dtype f16 --threads 2 --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"

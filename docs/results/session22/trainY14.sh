#!/usr/bin/env bash
# Y14: Y's command (session21/trainY.sh: same init, data and seed 23) on a 14,000-step schedule
# instead of 10,000, the schedule of session 13's M. With the seed and the data equal, the batch
# order is Y's; only the learning rate differs from step 1 on. Asks whether a checkpoint taken at
# step 10000 of 14,000 (the learning rate still about a fifth of its peak, as M's was) is the
# better partner for M than Y's own steps 8000 and 10000. Extra arguments (--resume) are passed on.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s22
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* runs/data/s21/pm/* | paste -sd,)
exec target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA \
  --out runs/s22/Y14 --history 8 --state-dropout 0.3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 14000 \
  --cache-dtype f16 --threads 2 --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"

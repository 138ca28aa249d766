#!/usr/bin/env bash
# Y: session 20's X (V's command from session 12's model, commit 4708c91; every place-miss set
# weighted once) with another seed (23, X: 22) and the 300 Thrice place-miss demonstrations of
# record_pm.sh here beside the 300 Twice ones. Meant alone and as X's partner in a mean: both
# runs carry the place-miss data, so their mean should not undo it the way the means with M do.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s21
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* runs/data/s21/pm/* | paste -sd,)
exec target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA \
  --out runs/s21/Y --history 8 --state-dropout 0.3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
  --cache-dtype f16 --threads 2 --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress

#!/usr/bin/env bash
# V: S's command (session 16) from session 12's model (commit 4708c91), on the demonstrations,
# rounds 1-3, plus 800 Cover-and-Stack demonstrations with --place-miss-rate 1 weighted twice.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19
while ! grep -q "r3 done" runs/s19/regen.log; do sleep 20; done
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* | paste -sd,)
N=$(echo $DATA | tr , '\n' | wc -l)
REPEAT=$(printf '1,%.0s' $(seq $N))2,2
target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA,$D/pm/a,$D/pm/b --data-repeat $REPEAT \
  --out runs/s19/V --history 8 --state-dropout 0.3 --lr 3e-4 --warmup-ratio 0.05 --seed 22 --steps 10000 \
  --cache-dtype f16 --threads 2 --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress

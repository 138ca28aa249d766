#!/usr/bin/env bash
# X: session 19's V (S's command from session 12's model, commit 4708c91, seed 22, 10,000 steps)
# with every place-miss set weighted once: session 19's 800 Cover-and-Stack demonstrations
# (V weighted them twice) and session 20's 300 Twice and 250 Swap ones (record_pm.sh here).
# Data: docs/results/session19/regen.sh and record_pm.sh, then this directory's record_pm.sh.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s20
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* | paste -sd,)
exec target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA \
  --out runs/s20/X --history 8 --state-dropout 0.3 --lr 3e-4 --warmup-ratio 0.05 --seed 22 --steps 10000 \
  --cache-dtype f16 --threads 2 --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress

#!/usr/bin/env bash
# F: the trained single-frame baseline of Z's recipe. Z's command (session21/trainZ.sh) with the
# base stage in place of the hamlet stage: the same init (session 12's model, commit 4708c91),
# data, seed (23), schedule, state dropout and lead weight, the backbone frozen (--freeze
# backbone., so the base stage reads the same cached per-frame features as Z), and the action
# head conditioned on the current frame alone (memory_mode single_frame). The memory module is
# not used, so the only difference from Z is the history.
# Needs session23/demos.sh and dagger.sh first (the data, and runs/s19/model-4708c91 from git).
# OUT=DIR writes the run elsewhere; extra arguments are passed on (e.g. --stop-at 8000, --resume).
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s24
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* runs/data/s21/pm/* | paste -sd,)
exec target/release/hamlet train base --init runs/s19/model-4708c91 --data $DATA --freeze backbone. \
  --out "${OUT:-runs/s24/F}" --state-dropout 0.3 --lead-weight 4:3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
  --cache-dtype f16 --threads 2 --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"

#!/usr/bin/env bash
# Is `hamlet train` bit-reproducible on one machine? Z's command (session21/trainZ.sh) twice,
# stopped after STEPS steps (default 30; --stop-at keeps Z's 10,000-step schedule), reading the
# feature cache Z filled, and the two model.safetensors compared byte for byte.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s23
STEPS=${1:-30}
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* runs/data/s21/pm/* | paste -sd,)
for r in a b; do
  rm -rf runs/s23/det-$r
  /usr/bin/time -f "run $r: %e s" target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA \
    --out runs/s23/det-$r --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
    --cache-dtype f16 --threads 2 --checkpoint-every 0 --feature-cache runs/fc --no-progress --stop-at $STEPS 2>&1 | grep -v INFO
done
if cmp runs/s23/det-a/model.safetensors runs/s23/det-b/model.safetensors; then
  echo "after $STEPS steps the two runs wrote identical model.safetensors"
else
  echo "after $STEPS steps the two runs' model.safetensors differ"
fi

#!/usr/bin/env bash
# Resume against uninterrupted training on the real data: Z's command stopped at step HALF,
# resumed to step 2×HALF, and compared byte for byte with determinism.sh's uninterrupted run
# (runs/s23/det-a, which must have been run with STEPS = 2×HALF; default HALF 15).
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s23
HALF=${1:-15}
D=runs/data/s19
DATA=$(ls -d $D/clean/* $D/noisy/* $D/r1/* $D/r2/* $D/r3/* $D/pm/a $D/pm/b runs/data/s20/pm/* runs/data/s21/pm/* | paste -sd,)
rm -rf runs/s23/det-r
for stop in $HALF $((2 * HALF)); do
  resume=$([ $stop = $HALF ] || echo --resume)
  target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data $DATA \
    --out runs/s23/det-r --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
    --cache-dtype f16 --threads 2 --checkpoint-every 0 --feature-cache runs/fc --no-progress --stop-at $stop $resume 2>&1 | grep -v INFO
done
if cmp runs/s23/det-a/model.safetensors runs/s23/det-r/model.safetensors; then
  echo "stopped at $HALF and resumed to $((2 * HALF)): identical to the uninterrupted run"
else
  echo "stopped at $HALF and resumed to $((2 * HALF)): differs from the uninterrupted run"
fi

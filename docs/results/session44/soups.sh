#!/usr/bin/env bash
# Session 44: two-way means of the built-in model with the FS-family runs, which trade Twice for
# Swap Cubes and Cover-and-Stack (FS0H step 3000: Cover-and-Stack 24 % full, Twice 2 %), in case
# the mean keeps the built-in model's Twice and the runs' other tasks (all fine-tuned from the
# built-in model's weights, the case where weight means work). SOUPH = mean(built-in, FS0H 3000),
# SOUP0 = mean(built-in, FS0 3000); each screened on seed 5000 (f16, K = 4, zero noise, two lanes).
# Usage: soups.sh  → runs/s44/SOUP{H,0}, runs/s19/eval-SOUP{H,0}1-*-5000.*
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
B=runs/s42/builtin-f32
for S in H:FS0H 0:FS0; do
  OUT=runs/s44/SOUP${S%%:*}
  [ -f $OUT/model.safetensors ] || python docs/results/average_checkpoints.py $B runs/s44/${S#*:}/step-003000 $OUT
done
printf '%s\n' "SOUPH CoverAndStack 53500" "SOUPH PickPlaceTwice 53501" "SOUPH SwapCubes 53502" \
  "SOUP0 CoverAndStack 53503" "SOUP0 PickPlaceTwice 53504" "SOUP0 SwapCubes 53505" | \
  xargs -P 2 -L 1 bash -c 'SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" \
    docs/results/session19/evaldir.sh ${0}1-$1 runs/s44/$0 $2 5000 $1 > /dev/null'
python3 docs/results/session36/summary.py SOUPH:1 SOUP0:1

#!/usr/bin/env bash
# Session 44: SOUP0 (mean of the built-in model of sessions 38–43 and FS0 step 3000) lost Thrice
# (4 % full on seed 9000 against 40 %); the same two with the built-in model weighted W (0.5 in
# SOUP0), on all four tasks at one seed, two lanes. Usage: soup_weights.sh W NAME SEED
#   → runs/s44/NAME, runs/s19/eval-NAME1-<TASK>-SEED.*
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
W=$1 NAME=$2 SEED=$3
[ -f runs/s44/$NAME/model.safetensors ] || python docs/results/average_checkpoints.py runs/s42/builtin-f32 \
  runs/s44/FS0/step-003000 runs/s44/$NAME --weights "$W,$(python3 -c "print(round(1 - $W, 6))")"
P=$((53700 + SEED % 997 * 4))  # apart per seed, so two seeds can run at once
printf "%s\n" "PickPlaceThrice $P" "CoverAndStack $((P + 1))" "PickPlaceTwice $((P + 2))" "SwapCubes $((P + 3))" | \
  NAME=$NAME SEED=$SEED xargs -P 2 -L 1 bash -c '[ -f runs/s19/eval-${NAME}1-$0-$SEED.json ] || \
  SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh ${NAME}1-$0 runs/s44/$NAME $1 $SEED $0 > /dev/null'
python3 docs/results/session36/summary.py "$NAME:1" --seed "$SEED" | tail -n 1

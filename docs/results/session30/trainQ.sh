#!/usr/bin/env bash
# Q: session 29's P (the built-in model trained on at lr 2e-5, warm-up 5 %, cosine over 4000
# steps, Z's data and loss) with round 5 added (round5.sh: the built-in model's own states,
# labelled by the feedback expert), entering each pass twice. P is the control (session 30 ran
# it again on this machine from the same init as PC, see README.md).
# The init is the built-in model as shipped (src/model/builtin, f16 weights of L step 8000; P
# started from the f32 checkpoint, which this machine no longer has). Seed 34, a checkpoint
# every 1000 steps. Usage: [THREADS=N] [SEED=N] [LR=X] trainQ.sh [OUT] (default runs/s30/Q); session 30
# ran THREADS=1 trainQ.sh, then THREADS=1 SEED=35 LR=5e-5 trainQ.sh runs/s30/Q5.
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -d runs/data/s30/r5/PickPlaceThrice ] || { echo "needs round 5: docs/results/session30/round5.sh" >&2; exit 1; }
R5=$(ls -d runs/data/s30/r5/*)
N_Z=$(echo "$Z_DIRS" | wc -l); N_R5=$(echo "$R5" | wc -l)
DATA=$(printf '%s\n%s\n' "$Z_DIRS" "$R5" | paste -sd,)
REPEAT=$( (for _ in $(seq "$N_Z"); do echo 1; done; for _ in $(seq "$N_R5"); do echo 2; done) | paste -sd,)
INIT=src/model/builtin SEED=${SEED:-34} LR=${LR:-2e-5} STEPS=4000 EVERY=1000 DATA="$DATA" \
  exec docs/results/session28/trainL.sh "${1:-runs/s30/Q}" --data-repeat "$REPEAT"

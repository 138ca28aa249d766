#!/usr/bin/env bash
# Session 49: NAME = ½ SOUP0 (session 44's built-in model, from git: soup0.sh) + ½ RUN's step 3000 (a fine-tune of it, trainFT.sh), as
# SOUP0 = ½ LSM + ½ FS0 was made (session 44), screened on seed 5000 like every candidate (f16,
# K = 4, zero noise, 50 trials per task, LANES side by side, default 2).
# PARENT (default SOUP0) is the other half: runs/s42/builtin-f32 for a mean with
# LSM, the built-in model's parent, as SOUP0 itself was made.
# Usage: [LANES=N] [PARENT=DIR] soup.sh NAME RUN PORT, e.g. soup.sh S1t runs/s49/FTt 55100
#   → runs/s49/NAME, runs/s19/eval-NAME1-TASK-5000.{txt,json}
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
N=${1:?usage: soup.sh NAME RUN PORT} RUN=${2:?} P=${3:?}
. docs/results/session49/soup0.sh
make_soup0
[ -f runs/s49/$N/model.safetensors ] || \
  python docs/results/average_checkpoints.py "${PARENT:-$SOUP0_F16}" $RUN/step-003000 runs/s49/$N --weights 0.5,0.5
printf '%s\n' "CoverAndStack $P" "PickPlaceTwice $((P + 1))" "SwapCubes $((P + 2))" | N=$N xargs -P "${LANES:-2}" -L 1 bash -c \
  '[ -f runs/s19/eval-${N}1-$0-5000.json ] || SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" docs/results/session19/evaldir.sh ${N}1-$0 runs/s49/$N $1 5000 $0 > /dev/null'
python3 docs/results/session36/summary.py $N:1

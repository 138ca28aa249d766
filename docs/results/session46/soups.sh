#!/usr/bin/env bash
# Session 46: weight means of the built-in model's parent (LSM step 8000) with several of its
# 3000-step fine-tunes (FS0, session 44; FS0s31 and FS0C2, train_parts.sh), written as weights on
# the built-in model (SOUP0 = ½ LSM + ½ FS0), LSM and the new runs, so FS0 itself is not needed:
#   S3a = ½ SOUP0 + ¼ LSM + ¼ FS0s31          = ½ LSM + ¼ FS0 + ¼ FS0s31
#   S3c = ½ SOUP0 + ¼ LSM + ¼ FS0C2           = ½ LSM + ¼ FS0 + ¼ FS0C2
#   S4  = ⅓ SOUP0 + ⅓ LSM + ⅙ FS0s31 + ⅙ FS0C2 = ½ LSM + ⅙ each fine-tune
#   U4  = ½ SOUP0 + ¼ FS0s31 + ¼ FS0C2         = ¼ each of the four
# each screened on seed 5000 like session 44's (f16, K = 4, zero noise, 50 trials per task, two
# lanes). Usage: soups.sh [NAME …] (default all four) → runs/s46/NAME, runs/s19/eval-NAME1-*-5000.*
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
B=src/model/builtin L=runs/s42/lsm-f16 A=runs/s46/FS0s31/step-003000 C=runs/s46/FS0C2/step-003000
declare -A MIX=(
  [S3a]="$B $L $A --weights 0.5,0.25,0.25"
  [S3c]="$B $L $C --weights 0.5,0.25,0.25"
  [S4]="$B $L $A $C --weights 0.3333333,0.3333333,0.1666667,0.1666667"
  [U4]="$B $A $C --weights 0.5,0.25,0.25"
)
NAMES=("$@"); [ ${#NAMES[@]} -gt 0 ] || NAMES=(S3a S3c S4 U4)
JOBS=() P=53600
for N in "${NAMES[@]}"; do
  set -- ${MIX[$N]}
  W=${@: -1}; set -- "${@:1:$#-2}"
  [ -f runs/s46/$N/model.safetensors ] || python docs/results/average_checkpoints.py "$@" runs/s46/$N --weights $W
  for T in CoverAndStack PickPlaceTwice SwapCubes; do JOBS+=("$N $T $P"); P=$((P + 1)); done
done
printf '%s\n' "${JOBS[@]}" | xargs -P 2 -L 1 bash -c 'SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" \
  docs/results/session19/evaldir.sh ${0}1-$1 runs/s46/$0 $2 5000 $1 > /dev/null'
python3 docs/results/session36/summary.py $(printf '%s:1 ' "${NAMES[@]}")

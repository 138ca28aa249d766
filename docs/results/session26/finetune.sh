#!/usr/bin/env bash
# Fine-tunes of Z (session 25's retraining of session 22's run, step 8000) for 3000 steps at
# lr 2e-4, Z's other settings. Usage: finetune.sh ARM OUT [extra args]
#   ARM = C: the control, Z's own data mix;
#   ARM = D: the same mix with the Cover-and-Stack demonstrations (clean and noisy, whose
#            transits pass a random lateral waypoint) replaced by record_nodetour.sh's
#            straight-transit ones (the DAgger rounds' feedback expert makes no detours).
set -euo pipefail
ARM=${1:?usage: finetune.sh C|D OUT}; OUT=${2:?usage: finetune.sh C|D OUT}; shift 2
cd "$(dirname "$0")/../../.."
[ -d runs/s25/Z/step-008000 ] || { echo "needs runs/s25/Z/step-008000 (session25/trainP.sh 0 runs/s25/Z --stop-at 8000)" >&2; exit 1; }
. docs/results/session26/z_data.sh
DIRS=$Z_DIRS
if [ "$ARM" = D ]; then
  [ -d runs/data/s26/nodetour-noisy ] || { echo "needs docs/results/session26/record_nodetour.sh" >&2; exit 1; }
  DIRS=$(echo "$DIRS" | grep -v -e "^$Z_DATA_ROOT/clean/CoverAndStack$" -e "^$Z_DATA_ROOT/noisy/CoverAndStack$"; echo runs/data/s26/nodetour-clean; echo runs/data/s26/nodetour-noisy)
fi
DATA=$(echo "$DIRS" | paste -sd,)
mkdir -p "$(dirname "$OUT")"
exec target/release/hamlet train hamlet --init runs/s25/Z/step-008000 --data "$DATA" \
  --out "$OUT" --state-dropout 0.3 --lead-weight 4:3 --lr 2e-4 --warmup-ratio 0.1 --seed 26 --steps 3000 \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"

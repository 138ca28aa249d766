#!/usr/bin/env bash
# R: Z's command exactly (session21/trainZ.sh as session25/trainP.sh 0 runs it: init 4708c91,
# Z's data, seed 23, --lead-weight 4:3, --state-dropout 0.3, a 10000-step schedule) with
# round4.sh's Cover-and-Stack DAgger round added, REPEAT times per pass (--data-repeat), so that
# the data are the only difference from runs/s25/Z.
# Usage: trainR.sh REPEAT OUT [extra args]. Session 27 ran REPEAT = 1 (runs/s27/R1) and 3
# (runs/s27/R3) side by side with THREADS=1 and --stop-at 8000; each holds its ~12 GB of cached
# features in memory, so two need more than 24 GiB (R1 was killed and resumed with --resume).
set -euo pipefail
REPEAT=${1:?usage: trainR.sh REPEAT OUT [extra args]}; OUT=${2:?usage}; shift 2
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
[ -d runs/s19/model-4708c91 ] || { echo "needs runs/s19/model-4708c91 (docs/results/session23/demos.sh)" >&2; exit 1; }
[ -d runs/data/s27/r4/cover-b ] || { echo "needs runs/data/s27/r4 (docs/results/session27/round4.sh)" >&2; exit 1; }
N=$(echo "$Z_DIRS" | wc -l)
DATA=$( (echo "$Z_DIRS"; echo runs/data/s27/r4/cover-a; echo runs/data/s27/r4/cover-b) | paste -sd,)
REPEATS=$( (yes 1 | head -n "$N"; echo "$REPEAT"; echo "$REPEAT") | paste -sd,)
mkdir -p "$(dirname "$OUT")"
exec target/release/hamlet train hamlet --init runs/s19/model-4708c91 --data "$DATA" --data-repeat "$REPEATS" \
  --out "$OUT" --history 8 --state-dropout 0.3 --lead-weight 4:3 --lr 3e-4 --warmup-ratio 0.05 --seed 23 --steps 10000 \
  --cache-dtype f16 --threads "${THREADS:-2}" --checkpoint-every 1000 --keep-checkpoints --feature-cache runs/fc --no-progress "$@"

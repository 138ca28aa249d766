#!/usr/bin/env bash
# Session 41 (written, not yet run): `LSS2` = session 40's `LSS` (the built-in model's command,
# `LSM`, with the settled Pick-and-Place sets of session40/record_settle.sh added) where every
# seeded Pick-and-Place set is replaced by its settled re-recording (record_settle_all.sh: the
# same episodes up to the success step, then 16 steps onto the exact ready pose, holding). Only
# the DAgger rounds r1–r3 still end short and moving. About 330k frames are new to the feature
# cache; they are encoded as batches first need them (~77 frames/s per thread), so this run
# takes ~30 min longer than LSS.
# Usage: [THREADS=N] trainLSS2.sh [extra args, e.g. --resume]
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session26/z_data.sh
for M in runs/data/s38/gm/.done runs/data/s40/settle/.done runs/data/s41/settle/.done; do
  [ -f $M ] || { echo "needs $M: see the scripts of sessions 38, 40 and 41 (record_gm.sh, record_settle.sh, record_settle_all.sh)" >&2; exit 1; }
done
S=runs/data/s41/settle
DATA=$(printf '%s\n' "$Z_DIRS" runs/data/s38/gm/{PickPlaceTwice,CoverAndStack,SwapCubes,PickPlaceThrice} \
  runs/data/s40/settle/{PickPlaceTwice,PickPlaceThrice} | sed \
  -e "s#^runs/data/s19/\(clean\|noisy\)/\(PickPlaceTwice\|PickPlaceThrice\)\$#$S/\1/\2#" \
  -e "s#^runs/data/s20/pm/PickPlaceTwice\$#$S/pm/PickPlaceTwice#" \
  -e "s#^runs/data/s21/pm/\(PickPlaceThrice-[ab]\)\$#$S/pm/\1#" \
  -e "s#^runs/data/s38/gm/\(PickPlaceTwice\|PickPlaceThrice\)\$#$S/gm/\1#" | paste -sd,)
INIT=runs/s34/HS/step-010000 DATA="$DATA" exec docs/results/session28/trainL.sh runs/s41/LSS2 --stop-at 8000 "$@"

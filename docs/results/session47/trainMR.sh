#!/usr/bin/env bash
# Session 47: a mixed memory window for Cover-and-Stack's blind final approach. The cube
# vanishes from both cameras a median 9 steps before the release (session46's cover_place.py)
# and the built-in model's window (8 entries 16 steps apart) holds no frame newer than 16 steps;
# session 46's W8 (15 entries 8 apart, same reach) left Cover where it was. Here the window
# keeps the 8 spaced entries (reach 112 steps) and adds the last three calls at K = 4:
# `--history-recent 4,8,12` → offsets −112 … −16, −12, −8, −4, 0 (11 entries). The built-in
# model (SOUP0, f32) is trained on for 3000 steps with session 44's FS0 settings
# (session42/trainFS.sh, state always given). The memory's RoPE positions are slot indices, so
# no tensor changes; the memory module meets three more slots.
# Usage: [RECENT=R,R…] [OUT=DIR] trainMR.sh → runs/s47/MR (+ .log)
set -euo pipefail
cd "$(dirname "$0")/../../.."
INIT=runs/s47/builtin-f32
[ -f $INIT/model.safetensors ] || target/release/hamlet model convert src/model/builtin --out $INIT --dtype f32 > /dev/null
OUT=${OUT:-runs/s47/MR}
mkdir -p "$(dirname "$OUT")"
INIT=$INIT OUT=$OUT STATE_DROPOUT=0 HISTORY=8 THREADS=${THREADS:-2} \
  exec bash docs/results/session42/trainFS.sh --history-recent "${RECENT:-4,8,12}" > "$OUT.log" 2>&1

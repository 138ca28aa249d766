#!/usr/bin/env bash
# Session 46: does a nearer memory entry help Cover-and-Stack's blind final approach? The cube
# vanishes from both cameras a median 9 steps before the release (cover_place.py), and the
# built-in model's window (8 entries 16 steps apart) holds no frame newer than 16 steps. Here
# the built-in model (SOUP0, f32) trained on for 3000 steps (session 44's FS0 settings:
# session42/trainFS.sh, state always given) with the window 15 entries 8 steps apart, the
# same reach (112 steps); the memory's RoPE positions are slot indices, so no tensor changes.
# Session 26 compared the same window trained from scratch (`S8`: a tie with the 16-step one).
# Usage: trainW8.sh → runs/s46/W8 (+ .log)
set -euo pipefail
cd "$(dirname "$0")/../../.."
INIT=runs/s45/builtin-f32
[ -f $INIT/model.safetensors ] || target/release/hamlet model convert src/model/builtin --out $INIT --dtype f32 > /dev/null
INIT=$INIT OUT=runs/s46/W8 STATE_DROPOUT=0 HISTORY=15 THREADS=${THREADS:-2} \
  exec bash docs/results/session42/trainFS.sh --history-stride 8 > runs/s46/W8.log 2>&1

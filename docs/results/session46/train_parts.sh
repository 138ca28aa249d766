#!/usr/bin/env bash
# Session 46: more ingredients for the built-in model's weight mean. The built-in model
# (session 44's SOUP0) = mean(LSM step 8000, FS0), FS0 being LSM trained on for 3000 steps on
# session 42's settled data with the state always given (session44/trainFS0.sh). Model soups
# gain with more fine-tunes of one parent, so two more of LSM, each differing from FS0 in one
# thing, both on session42/record_fs.sh's data, one thread each side by side:
#   FS0s31: the training seed (31 instead of 29: batch order and flow-matching noise);
#   FS0C2:  every Cover-and-Stack set twice per pass (--data-repeat), seed 29 — Cover-and-Stack
#           (8–22 % full) is where the built-in model loses most.
# Usage: train_parts.sh  → runs/s46/{FS0s31,FS0C2} (+ .log)
set -euo pipefail
cd "$(dirname "$0")/../../.."
T=docs/results/session42/trainFS.sh
. docs/results/session42/fs_common.sh
# the f32 init, made here once: trainFS.sh makes it when missing, and two runs starting
# together would race on it
make_lsm_f32
# --data-repeat in FS_DATA's order (fs_common.sh): the five Cover-and-Stack sets twice
COVER2=2,1,2,1,2,2,1,2,1,1,1,1,1,1,1,1,1,1
[ -f runs/s46/FS0s31/step-003000/model.safetensors ] || \
  THREADS=1 STATE_DROPOUT=0 SEED=31 OUT=runs/s46/FS0s31 bash $T > runs/s46/FS0s31.log 2>&1 &
[ -f runs/s46/FS0C2/step-003000/model.safetensors ] || \
  THREADS=1 STATE_DROPOUT=0 OUT=runs/s46/FS0C2 bash $T --data-repeat $COVER2 > runs/s46/FS0C2.log 2>&1 &
wait
tail -n 1 runs/s46/FS0s31.log runs/s46/FS0C2.log

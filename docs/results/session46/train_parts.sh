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
# the f32 init (LSM, from the last commit that shipped it), made here once: trainFS.sh makes it
# when missing, and two runs starting together would race on it
I=runs/s42/builtin-f32
if [ ! -f $I/model.safetensors ]; then
  mkdir -p runs/s42/lsm-f16
  for f in config.json model.safetensors stats.json tokenizer.json; do
    git show 67e6aec7b800cd4b96eb0db1070ad5ebe0720b7b:src/model/builtin/$f > runs/s42/lsm-f16/$f
  done
  target/release/hamlet model convert runs/s42/lsm-f16 --out $I --dtype f32 > /dev/null
fi
# --data order of trainFS.sh: s19 clean/{Cover,Swap}, noisy/{Cover,Swap}, pm/a, pm/b (Cover
# place-miss), s20 pm/Swap, s38 gm/{Cover,Swap}, then the nine Pick-and-Place sets
COVER2=2,1,2,1,2,2,1,2,1,1,1,1,1,1,1,1,1,1
[ -f runs/s46/FS0s31/step-003000/model.safetensors ] || \
  THREADS=1 STATE_DROPOUT=0 SEED=31 OUT=runs/s46/FS0s31 bash $T > runs/s46/FS0s31.log 2>&1 &
[ -f runs/s46/FS0C2/step-003000/model.safetensors ] || \
  THREADS=1 STATE_DROPOUT=0 OUT=runs/s46/FS0C2 bash $T --data-repeat $COVER2 > runs/s46/FS0C2.log 2>&1 &
wait
tail -n 1 runs/s46/FS0s31.log runs/s46/FS0C2.log

#!/usr/bin/env bash
# Session 34: the second scene schedule of a tower, as session 31 made S8b from S8 (init its
# step 6000, lr 5e-4, seed 1, 10,000 steps, the init's normalization kept), then the clear-frame
# probe of steps 5000 and 10000 (S8b: cube x 0.023 / 0.022 and 0.020 / 0.019).
# Usage: second.sh NAME INIT   (checkpoints in runs/s34/NAME, probes in runs/s34/probe-NAME-STEP.txt)
set -euo pipefail
NAME=${1:?usage: second.sh NAME INIT}; INIT=${2:?usage: second.sh NAME INIT}
cd "$(dirname "$0")/../../.."
S31=docs/results/session31
OUT=runs/s34/$NAME
mkdir -p runs/s34
[ -d $OUT/step-010000 ] || INIT=$INIT LR=5e-4 SEED=1 STEPS=10000 EVERY=2500 bash $S31/train_scene.sh $OUT - \
  $([ -f $OUT/trainer_state.json ] && echo --resume) >> runs/s34/$NAME.log 2>&1
for STEP in 010000 005000; do
  bash $S31/probe.sh $OUT/step-$STEP runs/s34/probe-$NAME-$STEP.txt
done
echo "$NAME done $(date -u +%FT%TZ)"

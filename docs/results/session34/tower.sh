#!/usr/bin/env bash
# Session 34: one scene stage of a candidate vision tower, as session 31 trained S8 (all of
# runs/data/s19, lr 1e-3, 6000 steps, seed 0, --threads 1), then session 31's clear-frame probe
# of its steps 4000 and 6000, to set beside S8 step 6000 (cube x 0.025 / 0.025, moments / mean
# image token; session31/probe.sh).
# Usage: tower.sh NAME CONFIG   (checkpoints in runs/s34/NAME, probes in runs/s34/probe-NAME-STEP.txt)
set -euo pipefail
NAME=${1:?usage: tower.sh NAME CONFIG}; CONFIG=${2:?usage: tower.sh NAME CONFIG}
cd "$(dirname "$0")/../../.."
S31=docs/results/session31
OUT=runs/s34/$NAME
mkdir -p runs/s34
[ -d $OUT/step-006000 ] || bash $S31/train_scene.sh $OUT $CONFIG \
  $([ -f $OUT/trainer_state.json ] && echo --resume) >> runs/s34/$NAME.log 2>&1
for STEP in 006000 004000; do
  bash $S31/probe.sh $OUT/step-$STEP runs/s34/probe-$NAME-$STEP.txt
done
echo "$NAME done $(date -u +%FT%TZ)"

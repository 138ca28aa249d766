#!/usr/bin/env bash
# Session 51: can more scene training make the tower read the cube to what Cover-and-Stack needs?
# reading_budget.py says a cover aimed with a reading error of σ = 0.01 per axis (MAE ≈ 0.008)
# lands in 99 % of trials and σ = 0.02 (what the built-in model's releases show) in 66 %.
# A third scene schedule (session 34's item 2: ST2b was still improving at its step 10000) on
# the built-in model's own backbone (S1r's; its tower is session 34's ST2b, frozen since), with
# its scene probes, trained on session 42's data (the HAMLET stage's) for 10,000 steps at lr 5e-4 (the second
# schedule's), the init's target normalization kept; then session 31's clear-frame probe of the
# built-in model and of steps 5000 and 10000.
# Usage: [THREADS=2] third_scene.sh   (checkpoints in runs/s51/SC3, probes in runs/s51/probe-*.txt)
set -euo pipefail
cd "$(dirname "$0")/../../.."
. docs/results/session42/fs_common.sh
OUT=runs/s51/SC3 INIT=runs/s51/builtin-f32
mkdir -p runs/s51
[ -f $INIT/model.safetensors ] || target/release/hamlet model convert src/model/builtin --out $INIT --dtype f32 > /dev/null
[ -f runs/s51/probe-builtin.txt ] || bash docs/results/session31/probe.sh src/model/builtin runs/s51/probe-builtin.txt
[ -d $OUT/step-010000 ] || target/release/hamlet train scene --init $INIT --keep-stats --data "$FS_DATA" --out $OUT \
  --lr 5e-4 --warmup-ratio 0.05 --seed 2 --steps 10000 --threads "${THREADS:-2}" --checkpoint-every 2500 \
  --keep-checkpoints --no-progress $([ -f $OUT/trainer_state.json ] && echo --resume) >> runs/s51/SC3.log 2>&1
for STEP in 005000 010000; do
  [ -f runs/s51/probe-SC3-$STEP.txt ] || bash docs/results/session31/probe.sh $OUT/step-$STEP runs/s51/probe-SC3-$STEP.txt
done
echo "third_scene.sh done $(date -u +%FT%TZ)"

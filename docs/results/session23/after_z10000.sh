#!/usr/bin/env bash
# Z resumed from step 8000 to the end of its schedule (session21/trainZ.sh --resume), then its
# step 10000 alone on seed 5000, two halves of the tasks side by side: the step-for-step
# comparison with Y (session 21: Y step 10000 alone 19.3).
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
docs/results/session21/trainZ.sh --resume > runs/s21/Z-resume.log 2>&1
F=runs/s22/Z-f16/step-10000
target/release/hamlet model convert runs/s21/Z/step-010000 --out $F --dtype f16 > /dev/null
export SERVE_FLAGS="--actions-per-call 4 --noise-scale 0"
docs/results/session19/evaldir.sh Z10000-a $F 50810 5000 PickPlaceTwice,CoverAndStack &
docs/results/session19/evaldir.sh Z10000-b $F 50820 5000 SwapCubes,PickPlaceThrice &
wait

#!/usr/bin/env bash
# Cover-and-Stack alone, 50 trials, at seeds 9000 and 13000, for P10 and the same-machine control
# Z (step 8000, f16, K = 4, zero noise: session24/eval_f16.sh), two at a time: does P10's Cover
# Cube (18 % against Z's 8 % at seed 5000) hold on other layouts?
set -euo pipefail
cd "$(dirname "$0")/../../.."
E=docs/results/session24/eval_f16.sh
for seed in 9000 13000; do
  $E P10 runs/s25/P10 8000 5327${seed:0:1} $seed CoverAndStack &
  $E Z runs/s25/Z 8000 5328${seed:0:1} $seed CoverAndStack &
  wait
done
echo "done $(date)"

#!/usr/bin/env bash
# Session 38: the new built-in model as shipped (`hamlet serve` with no model flags, after the
# rebuild): every task on seed 5000 (the three averaged tasks must give LSM step 8000's row, the
# evaluation being deterministic, plus Thrice), and Thrice on seeds 9000 and 13000; two lanes.
set -euo pipefail
cd "$(dirname "$0")/../../.."
docs/results/session28/eval_builtin.sh 5000 51290 &
( TASKS=PickPlaceThrice docs/results/session28/eval_builtin.sh 9000 51291
  TASKS=PickPlaceThrice docs/results/session28/eval_builtin.sh 13000 51291 ) &
wait

#!/usr/bin/env bash
# Session 46: the built-in model (SOUP0) served at another actions-per-call than its 4. K must
# divide the history spacing (16), so 1, 2, 8 or 16; session 39 measured 2 and 8 on LSM, its
# parent (42.7 / 31.3 against 52.7 at 4), never on the mean. With K = 2 the policy re-plans
# twice as often through Cover-and-Stack's blind final approach (the cube hidden a median 9
# steps before the release). Seed 5000, 50 trials per task, zero noise, two lanes.
# Usage: screen_k.sh [K …] (default 2) → runs/s19/eval-K<K>1-TASK-5000.*
set -euo pipefail
cd "$(dirname "$0")/../../.."
KS=("$@"); [ ${#KS[@]} -gt 0 ] || KS=(2)
P=53700
for K in "${KS[@]}"; do
  for T in CoverAndStack PickPlaceTwice SwapCubes; do echo "$K $T $P"; P=$((P + 1)); done
done | xargs -P 2 -L 1 bash -c 'SERVE_FLAGS="--actions-per-call $0 --noise-scale 0" \
  docs/results/session19/evaldir.sh K${0}1-$1 src/model/builtin $2 5000 $1 > /dev/null'
python3 docs/results/session36/summary.py $(printf 'K%s:1 ' "${KS[@]}")

#!/usr/bin/env bash
# Session 39: a fourth DAgger round (session 19's r1–r3 were driven by models of sessions 13–18),
# driven by the built-in model's weights (`LSM` step 8000, K = 4, zero noise), the expert
# executing 30 % of the chunks and labelling every state: 200 Cover-and-Stack episodes (seeds
# 220000…, where the policy fails most), 100 Twice (221000…), 100 Swap (222000…), 50 Thrice
# (223000…), one task after another on one server; data in runs/data/s39/r4/TASK.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s19 && . .venv/bin/activate
. docs/results/session18/serve.sh
D=runs/data/s39/r4
start_server 52820 runs/s19/serve-r4.log --checkpoint runs/s38/LSM-f16/step-8000 --actions-per-call 4 --noise-scale 0
while read -r T N SEED; do
  python -m hamlet_client.dagger --server 127.0.0.1:52820 --task $T --episodes $N --seed $SEED --out $D/$T \
    --beta 0.3 --correct-radius 0.12 --quiet --overwrite
  echo "$T done $(date -u +%H:%M:%S)"
done <<'LIST'
CoverAndStack 200 220000
PickPlaceTwice 100 221000
SwapCubes 100 222000
PickPlaceThrice 50 223000
LIST
touch $D/.done

#!/usr/bin/env bash
# M ½ + Z step 10000 ½ (Z as retrained here) on the three seeds at once (session22/eval_mean_m.sh).
set -euo pipefail
cd "$(dirname "$0")/../../.."
docs/results/session22/eval_mean_m.sh Z 10000 5000 50830 &
sleep 30  # the first job writes the mean; the others reuse it
docs/results/session22/eval_mean_m.sh Z 10000 9000 50840 &
docs/results/session22/eval_mean_m.sh Z 10000 13000 50850 &
wait

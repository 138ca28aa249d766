#!/usr/bin/env bash
# Is `hamlet train` bit-reproducible on one machine? Z's command (session21/trainZ.sh) twice,
# stopped after STEPS steps (default 30; --stop-at keeps Z's 10,000-step schedule), reading the
# feature cache Z filled, and the two model.safetensors compared byte for byte.
set -euo pipefail
cd "$(dirname "$0")/../../.." && mkdir -p runs/s23
STEPS=${1:-30}
for r in a b; do
  rm -rf runs/s23/det-$r
  OUT=runs/s23/det-$r docs/results/session21/trainZ.sh --stop-at $STEPS 2>&1 | grep -v INFO
done
if cmp runs/s23/det-a/model.safetensors runs/s23/det-b/model.safetensors; then
  echo "after $STEPS steps the two runs wrote identical model.safetensors"
else
  echo "after $STEPS steps the two runs' model.safetensors differ"
fi

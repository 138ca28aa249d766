#!/usr/bin/env bash
# Session 31's readout: scene_probe.py on Cover-and-Stack, 2400 layouts fitted on 2000, with every
# layout stopped before its first grasp (PROBE_PHASE=clear: nothing held or covered, every object
# in view), or at a random step of its first 150 (PHASE=any, the earlier sessions' frames).
# Usage: [PHASE=clear|any] probe.sh CKPT OUT_TXT
set -euo pipefail
CKPT=${1:?usage: probe.sh CKPT OUT_TXT}; OUT=${2:?usage: probe.sh CKPT OUT_TXT}
cd "$(dirname "$0")/../../.."
[ -x .venv/bin/python ] || { echo "needs .venv (python3 -m venv .venv && .venv/bin/pip install './clients/python[test]')" >&2; exit 1; }
mkdir -p "$(dirname "$OUT")"
PROBE_PHASE=${PHASE:-clear} PROBE_LAYOUTS=2400 PROBE_TRAIN=2000 \
  .venv/bin/python docs/results/diagnostics/scene_probe.py "$CKPT" CoverAndStack > "$OUT"
